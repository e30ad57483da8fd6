// @ts-check
/**
 * Thin wrappers over Cairn's API for the annotate page: every request the page makes goes
 * through here (except the `keepalive` flushes on leaving, which must outlive the page).
 */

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
 * The assignment the frames are fetched for, or null. Added to frame URLs (not thumbnails) so
 * that the browser caches frames per assignment: the server counts a frame for view coverage
 * only when it sent it during the assignment, so a frame cached in an earlier one must be
 * fetched again.
 * @type {number | null}
 */
let frameAssignment = null;

/** @param {number | null} assignment */
export function setFrameAssignment(assignment) {
  frameAssignment = assignment;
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
  const q =
    `start=${start}&count=${count}` +
    (kind === "thumbnails" ? `&step=${step}` : frameAssignment === null ? "" : `&assignment=${frameAssignment}`);
  const resp = await fetch(`/api/v1/episodes/${episode}/cameras/${encodeURIComponent(camera)}/${kind}?${q}`, {
    credentials: "same-origin",
  });
  if (!resp.ok) throw new ApiError(resp.status, "frames", `frames ${start}+${count}: ${resp.status}`, undefined);
  return splitFrames(await resp.arrayBuffer());
}

/**
 * GETs JSON that a newer request may make obsolete (`signal` aborts it). A failure is an
 * `ApiError` whose message is the server's, or `HTTP <status>` when the body says nothing.
 * @param {string} path
 * @param {AbortSignal} signal
 * @returns {Promise<any>}
 */
async function getJson(path, signal) {
  const resp = await fetch(path, { signal, headers: { Accept: "application/json" } });
  if (!resp.ok) {
    const body = await resp.json().catch(() => null);
    const e = body && typeof body === "object" && body.error ? body.error : {};
    const message = typeof e.message === "string" ? e.message : `HTTP ${resp.status}`;
    throw new ApiError(resp.status, e.code ?? "error", message, e.field);
  }
  return resp.json();
}

/**
 * A window of a sensor stream: samples with episode times in [startNs, endNs], at most
 * `maxPoints` of them (min/max buckets when there are more).
 * @param {string | number} episode
 * @param {string} stream
 * @param {number} startNs
 * @param {number} endNs
 * @param {number} maxPoints
 * @param {AbortSignal} signal
 * @returns {Promise<import("./plots/window.js").StreamWindow>}
 */
export function streamWindow(episode, stream, startNs, endNs, maxPoints, signal) {
  const path = `/api/v1/episodes/${encodeURIComponent(String(episode))}/streams/${encodeURIComponent(stream)}`
    + `?start_ns=${startNs}&end_ns=${endNs}&max_points=${maxPoints}`;
  return getJson(path, signal);
}

/**
 * The values of every stream at reference frame `k` (each stream's sample there).
 * @param {string | number} episode
 * @param {number} k
 * @param {AbortSignal} signal
 * @returns {Promise<import("./plots/readout.js").FrameValues>}
 */
export function frameValues(episode, k, signal) {
  return getJson(`/api/v1/episodes/${encodeURIComponent(String(episode))}/frames/${k}/values`, signal);
}
