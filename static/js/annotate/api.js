// @ts-check
/** Thin wrappers over Cairn's JSON API for the annotate page. */

/** An API failure with the server's error code and message. */
export class ApiError extends Error {
  /**
   * @param {number} status
   * @param {string} code
   * @param {string} message
   * @param {string | undefined} field
   */
  constructor(status, code, message, field) {
    super(message);
    this.status = status;
    this.code = code;
    this.field = field;
  }
}

/**
 * @param {string} method
 * @param {string} path
 * @param {unknown} [body]
 * @returns {Promise<any>}
 */
export async function call(method, path, body) {
  /** @type {RequestInit} */
  const init = { method, headers: {}, credentials: "same-origin" };
  if (body !== undefined) {
    init.headers = { "Content-Type": "application/json" };
    init.body = JSON.stringify(body);
  }
  const resp = await fetch(path, init);
  if (resp.status === 204) return null;
  const data = await resp.json().catch(() => ({}));
  if (!resp.ok) {
    const e = data.error ?? {};
    throw new ApiError(resp.status, e.code ?? "error", e.message ?? resp.statusText, e.field);
  }
  return data;
}

/**
 * Splits an `application/x-cairn-frames` body: per frame a little-endian u32 length, then JPEG.
 * @param {ArrayBuffer} buf
 * @returns {Blob[]}
 */
export function splitFrames(buf) {
  const view = new DataView(buf);
  /** @type {Blob[]} */
  const out = [];
  let at = 0;
  while (at + 4 <= buf.byteLength) {
    const n = view.getUint32(at, true);
    out.push(new Blob([buf.slice(at + 4, at + 4 + n)], { type: "image/jpeg" }));
    at += 4 + n;
  }
  return out;
}

/**
 * Fetches `count` frames (or thumbnails) from `start`.
 * @param {number} episode
 * @param {string} camera
 * @param {number} start
 * @param {number} count
 * @param {"frames" | "thumbnails"} kind
 * @param {number} [step]
 * @returns {Promise<Blob[]>}
 */
export async function fetchFrames(episode, camera, start, count, kind = "frames", step = 1) {
  const q = `start=${start}&count=${count}` + (kind === "thumbnails" ? `&step=${step}` : "");
  const resp = await fetch(`/api/v1/episodes/${episode}/cameras/${encodeURIComponent(camera)}/${kind}?${q}`, {
    credentials: "same-origin",
  });
  if (!resp.ok) throw new ApiError(resp.status, "frames", `frames ${start}+${count}: ${resp.status}`, undefined);
  return splitFrames(await resp.arrayBuffer());
}
