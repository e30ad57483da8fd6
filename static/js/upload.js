// @ts-check
/**
 * The ingest page: uploads episode files one after another with a progress bar per file
 * (XMLHttpRequest, because fetch reports no upload progress), then shows what became of each
 * (a new episode, one the project already had, or the refusal with the server's reason); uploads
 * a folder (a rosbag2 folder, a LeRobot dataset) in one request, each file named by its path
 * in the folder; and imports a file or folder from the server's import roots through the same API.
 */

import { call, ApiError } from "./annotate/api.js";

const root = /** @type {HTMLElement} */ (document.getElementById("ingest"));
const project = root.dataset.project;
const $ = (/** @type {string} */ id) => /** @type {HTMLElement} */ (document.getElementById(id));

/**
 * What both forms send: the batch, the row interval and the ROS 2 topic mapping file.
 * @returns {{batch: string, dt: number | undefined, topics: File | undefined}}
 */
function target() {
  const batch = /** @type {HTMLInputElement} */ ($("batch")).value.trim() || "default";
  const dtText = /** @type {HTMLInputElement} */ ($("dt")).value.trim();
  const topics = /** @type {HTMLInputElement} */ ($("topics")).files?.[0];
  return { batch, dt: dtText === "" ? undefined : Number(dtText), topics };
}

/**
 * One row of a file list: name, progress bar, result text.
 * @param {HTMLElement} list
 * @param {string} name
 */
function fileRow(list, name) {
  const li = document.createElement("li");
  const label = document.createElement("span");
  label.className = "name";
  label.textContent = name;
  label.title = name;
  const bar = document.createElement("progress");
  bar.max = 1;
  bar.value = 0;
  const result = document.createElement("span");
  result.className = "result";
  result.textContent = "waiting";
  li.dataset.state = "waiting";
  li.append(label, bar, result);
  list.append(li);
  return { li, bar, result };
}

/**
 * Shows an ingest outcome (the API's `Outcome`) on a row.
 * @param {{li: HTMLElement, bar: HTMLProgressElement, result: HTMLElement}} row
 * @param {any} outcome
 */
function showOutcome(row, outcome) {
  row.li.dataset.state = outcome.status;
  row.bar.value = 1;
  if (outcome.status === "ingested") {
    row.result.textContent = `new episode ${outcome.episode_id} (${outcome.frames} frames)`;
    row.li.dataset.episode = String(outcome.episode_id);
  } else if (outcome.status === "already_present") {
    row.result.textContent = `already in the project (episode ${outcome.episode_id})`;
    row.li.dataset.episode = String(outcome.episode_id);
  } else {
    row.result.textContent = `refused: ${outcome.error}`;
  }
}

/**
 * One upload request: a file, or a whole folder (its files named by their relative paths).
 * @typedef {{name: string, parts: {file: File, path: string}[]}} Upload
 */

/**
 * Uploads one file or folder; resolves with the API's outcome (a refusal is an outcome too).
 * @param {Upload} item
 * @param {{batch: string, dt: number | undefined, topics: File | undefined}} where
 * @param {(fraction: number) => void} progress
 * @returns {Promise<any>}
 */
function upload(item, where, progress) {
  return new Promise((resolve) => {
    const form = new FormData();
    form.append("batch", where.batch);
    if (where.dt !== undefined) form.append("dt", String(where.dt));
    // Before the file: a mapping the server refuses is refused before the upload streams in.
    if (where.topics) form.append("topics", where.topics, where.topics.name);
    for (const part of item.parts) form.append("file", part.file, part.path);
    const xhr = new XMLHttpRequest();
    xhr.open("POST", `/api/v1/projects/${project}/episodes`);
    xhr.responseType = "json";
    xhr.upload.addEventListener("progress", (e) => {
      if (e.lengthComputable) progress(e.loaded / e.total);
    });
    xhr.upload.addEventListener("load", () => progress(1));
    xhr.addEventListener("load", () => {
      const body = xhr.response ?? {};
      if (xhr.status === 200 || xhr.status === 201) resolve(body);
      else resolve({ status: "failed", source: item.name, error: body.error?.message ?? `HTTP ${xhr.status}` });
    });
    xhr.addEventListener("error", () => resolve({ status: "failed", source: item.name, error: "the connection failed" }));
    xhr.send(form);
  });
}

const uploadForm = /** @type {HTMLFormElement} */ ($("upload-form"));
uploadForm.addEventListener("submit", async (e) => {
  e.preventDefault();
  const input = /** @type {HTMLInputElement} */ ($("files"));
  const folder = /** @type {HTMLInputElement} */ ($("folder"));
  /** @type {Upload[]} */
  const files = [...(input.files ?? [])].map((f) => ({ name: f.name, parts: [{ file: f, path: f.name }] }));
  const inFolder = [...(folder.files ?? [])];
  if (inFolder.length) {
    // webkitRelativePath starts with the chosen folder's own name: `bag/metadata.yaml`.
    const parts = inFolder.map((f) => ({ file: f, path: f.webkitRelativePath || f.name }));
    files.push({ name: `${parts[0].path.split("/")[0]}/`, parts });
  }
  if (!files.length) return;
  const start = /** @type {HTMLButtonElement} */ ($("upload-start"));
  start.disabled = true;
  const list = $("upload-list");
  const summary = $("upload-summary");
  const where = target();
  const rows = files.map((f) => fileRow(list, f.name));
  /** @type {Record<string, number>} */
  const counts = { ingested: 0, already_present: 0, failed: 0 };
  for (const [i, file] of files.entries()) {
    const row = rows[i];
    row.li.dataset.state = "uploading";
    row.result.textContent = "uploading";
    const outcome = await upload(file, where, (fraction) => {
      row.bar.value = fraction;
      row.result.textContent = fraction < 1 ? `uploading ${Math.round(fraction * 100)}%` : "checking and parsing…";
    });
    // A file or folder of several episodes (robomimic's demos, a dataset) is answered with a
    // report: one row per episode, named `<file>#<demo>`, after the file's own row.
    const outcomes = Array.isArray(outcome.results) ? outcome.results : [outcome];
    if (outcomes.length > 1) {
      row.li.dataset.state = "done";
      row.bar.value = 1;
      row.result.textContent = `${outcomes.length} episodes`;
      let last = row.li;
      for (const one of outcomes) {
        const sub = fileRow(list, one.source);
        last.after(sub.li);
        last = sub.li;
        showOutcome(sub, one);
      }
    } else {
      showOutcome(row, outcomes[0]);
    }
    for (const one of outcomes) counts[one.status] = (counts[one.status] ?? 0) + 1;
    summary.textContent = `${i + 1} of ${files.length} done: ${counts.ingested} new, ${counts.already_present} already present, ${counts.failed} refused.`;
  }
  summary.dataset.done = "true";
  start.disabled = false;
  input.value = "";
  folder.value = "";
});

const importForm = /** @type {HTMLFormElement | null} */ (document.getElementById("import-form"));
importForm?.addEventListener("submit", async (e) => {
  e.preventDefault();
  const status = $("import-status");
  const list = $("import-list");
  const button = /** @type {HTMLButtonElement} */ ($("import-start"));
  const path = /** @type {HTMLInputElement} */ ($("import-path")).value.trim();
  button.disabled = true;
  status.textContent = "importing… (every file is parsed in turn; a large folder takes a while)";
  delete status.dataset.done;
  list.replaceChildren();
  try {
    const where = target();
    const topics = where.topics ? await where.topics.text() : undefined;
    const report = await call("POST", `/api/v1/projects/${project}/import`, { path, batch: where.batch, dt: where.dt, topics });
    for (const outcome of report.results) showOutcome(fileRow(list, outcome.source), outcome);
    status.textContent = `${report.ingested} new, ${report.already_present} already present, ${report.failed} refused.`;
    status.dataset.done = "true";
  } catch (err) {
    status.textContent = err instanceof ApiError ? `Not imported: ${err.message}` : String(err);
    status.dataset.done = "error";
  } finally {
    button.disabled = false;
  }
});
