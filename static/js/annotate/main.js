// @ts-check
/**
 * The annotate page: one frame-accurate timeline for every camera and sensor stream.
 * Wires the store (all state; every input is a command to `store.dispatch`) to its views: the
 * camera panels, the timeline, the plots, the form, the transport bar, playback, the keyboard,
 * autosave, view analytics and submission. Painting is one `requestAnimationFrame` callback
 * that draws only when the frame changed or its pictures arrived.
 */

import { call, ApiError, setFrameAssignment } from "./api.js";
import { Store } from "./store.js";
import { Cameras } from "./cameras.js";
import { Timeline } from "./timeline.js";
import { bindForm } from "./form.js";
import { installKeys } from "./keys.js";
import { keyBindings, parseFrame, transportCommands } from "./bindings.js";
import { outcomeCheck, unsetFields } from "./doc.js";
import { startPlayback } from "./playback.js";
import { Analytics } from "./analytics.js";
import { effortType } from "./effort.js";
import { SuggestPanel } from "./suggest_panel.js";

const root = /** @type {HTMLElement} */ (document.getElementById("annotate"));
const $ = (/** @type {string} */ id) => /** @type {HTMLElement} */ (document.getElementById(id));

/** Performance figures the browser tests and benchmarks read. */
const perf = { stepPaints: /** @type {number[]} */ ([]), played: 0, skipped: 0, late: 0, stalls: 0 };
/** @type {any} */ (window).__cairn = { perf };

async function boot() {
  const assignmentId = Number(root.dataset.assignment);
  const episodeId = Number(root.dataset.episode);
  const [view, episode, alignment] = await Promise.all([
    call("GET", `/api/v1/assignments/${assignmentId}`),
    call("GET", `/api/v1/episodes/${episodeId}`),
    call("GET", `/api/v1/episodes/${episodeId}/alignment`),
  ]);
  const frames = episode.frame_count;
  const store = new Store(frames, view.protocol);
  // The time windows, for the browser tests (the timeline's is drawn on a canvas, not in the DOM).
  /** @type {any} */ (window).__cairn.views = () => store.views;
  const submitted = view.assignment.status === "submitted";
  if (view.annotation) {
    store.dispatch({ type: "load", draft: { segments: view.annotation.segments, events: view.annotation.events, form: view.annotation } });
  } else if (view.draft) {
    store.dispatch({ type: "load", draft: view.draft });
  }

  setFrameAssignment(assignmentId);
  // An accepted annotation opens read-only: the page shows what was submitted, nothing edits it.
  const readOnly = () => {
    store.lock();
    for (const el of /** @type {HTMLFormElement} */ ($("record")).elements) {
      /** @type {HTMLInputElement} */ (el).disabled = true;
    }
    $("readonly-note").hidden = false;
  };
  // The page fits the window below the top bar (annotate.css): the bar's height is the browser's
  // to decide (it wraps in a narrow window), so it is measured rather than assumed.
  const fitTop = () => root.style.setProperty("--ann-top", `${Math.round(root.getBoundingClientRect().top + window.scrollY)}px`);
  fitTop();
  window.addEventListener("resize", fitTop);
  const cameras = new Cameras($("cameras"), episode, alignment);
  const timeline = new Timeline(/** @type {HTMLCanvasElement} */ ($("timeline")), store, episode);
  const analytics = new Analytics(assignmentId);
  bindForm(/** @type {HTMLFormElement} */ ($("record")), store);
  /** @type {{setFrame(k: number): void} | null} */
  let plots = null;
  import("./plots.js")
    .then((m) => {
      // The stack's order and collapsed charts are the annotator's, per project (this browser).
      const storageKey = `cairn.plots.project.${root.dataset.project}`;
      plots = m.createPlots($("plots"), { episode, alignment, store, storageKey });
      plots?.setFrame(store.frame);
    })
    .catch((e) => {
      $("plots").textContent = `Plots unavailable: ${e}`;
    });

  // ----- painting: one rAF callback, painting only when the frame changed or arrived -----
  let painted = -1;
  let stepStart = 0;
  const readout = $("frame-readout");
  const refTimes = alignment.frame_t_ns;
  function render() {
    const k = store.frame;
    const all = cameras.paint(k);
    if (all && painted !== k) {
      painted = k;
      cameras.panels.forEach((p, i) => analytics.shown(p.name, cameras.cameraFrame(i, k)));
      if (stepStart) {
        perf.stepPaints.push(performance.now() - stepStart);
        performance.measure("step-paint", { start: stepStart, end: performance.now() });
        stepStart = 0;
      }
    }
    readout.textContent = `frame ${k} / ${frames - 1} · ${(refTimes[k] / 1e9).toFixed(3)} s`;
    readout.dataset.frame = String(k);
    readout.dataset.painted = all ? String(k) : "";
    plots?.setFrame(k);
  }
  let scheduled = false;
  function schedule() {
    if (scheduled) return;
    scheduled = true;
    requestAnimationFrame(() => {
      scheduled = false;
      render();
    });
  }
  cameras.onLoad = schedule;
  // Time per annotation type: each edit takes the active time that led to it.
  store.subscribe((c) => {
    const type = c.docChanged ? effortType(c.command) : null;
    if (type) analytics.worked(type);
  });
  store.subscribe((c) => {
    if (!c.frameChanged) return;
    // The position is known at once; the pictures follow on the next animation frame.
    readout.dataset.frame = String(store.frame);
    if (c.frameChanged === "step" || c.frameChanged === "seek") {
      stepStart = performance.now();
      cameras.prefetch(store.frame - 16, store.frame + 32);
    }
    if (c.frameChanged === "seek") analytics.seek();
    schedule();
  });

  // ----- playback and the transport bar -----
  startPlayback({ store, cameras, frameTimes: refTimes, perf });
  const playButton = $("play-button");
  const speedSel = /** @type {HTMLSelectElement} */ ($("speed"));
  const laneLabel = $("lane-label");
  const showLane = () => {
    laneLabel.textContent = store.arm ? `lane: ${store.arm} arm (Tab switches)` : "lane: single";
  };
  store.subscribe((c) => {
    if (c.playingChanged) {
      // SVG icons, not the ⏸ glyph, which many fonts lack (it rendered as an empty box).
      playButton.dataset.playing = String(store.playing);
      playButton.setAttribute("aria-label", store.playing ? "Pause" : "Play");
      analytics.playback(store.playing, store.speed);
    }
    if (c.speedChanged) {
      speedSel.value = String(store.speed);
      if (store.playing) analytics.playback(true, store.speed);
    }
    if (c.armChanged) showLane();
  });
  speedSel.addEventListener("change", () => store.dispatch({ type: "setSpeed", speed: Number(speedSel.value) }));
  const gotoInput = /** @type {HTMLInputElement} */ ($("goto"));
  gotoInput.max = String(frames - 1);
  const gotoError = $("goto-error");
  const gotoRefused = (/** @type {string} */ why) => {
    gotoInput.setAttribute("aria-invalid", "true");
    gotoError.textContent = why;
  };
  gotoInput.addEventListener("keydown", (e) => {
    if (e.key !== "Enter") return;
    e.preventDefault();
    // A number field's value is "" for text it cannot read; say so rather than seek to 0.
    const parsed = parseFrame(gotoInput.validity.badInput ? "" : gotoInput.value, frames);
    if ("error" in parsed) return gotoRefused(parsed.error);
    store.dispatch({ type: "seek", frame: parsed.frame });
    gotoInput.blur();
  });
  gotoInput.addEventListener("input", () => {
    gotoInput.removeAttribute("aria-invalid");
    gotoError.textContent = "";
  });
  const transport = transportCommands(store);
  for (const b of root.querySelectorAll("[data-cmd]")) {
    const cmd = transport[/** @type {HTMLElement} */ (b).dataset.cmd ?? ""];
    if (cmd) b.addEventListener("click", () => store.dispatch(cmd));
  }
  $("zoom-fit").addEventListener("click", () => timeline.fit());
  // The episode checks' findings: spans under the ruler, and in words beside the timeline.
  call("GET", `/api/v1/episodes/${episodeId}/flags`)
    .then((/** @type {{flags: {code: string, start_frame: number, end_frame: number, severity: string}[]}} */ r) => {
      timeline.setFlags(r.flags);
      if (!r.flags.length) return;
      const note = $("flag-note");
      /** @type {Map<string, number>} */
      const counts = new Map();
      for (const f of r.flags) counts.set(f.code, (counts.get(f.code) ?? 0) + 1);
      note.textContent = `· checks: ${[...counts].map(([c, n]) => `${c.replaceAll("_", " ")}${n > 1 ? ` ×${n}` : ""}`).join(", ")} (orange under the ruler)`;
      note.title = r.flags.map((f) => `frames ${f.start_frame}–${f.end_frame}: ${f.code}`).join("\n");
      note.hidden = false;
      root.dataset.flags = String(r.flags.length);
    })
    .catch(() => {});
  showLane();

  // ----- autosave -----
  const saveState = $("save-state");
  let saveTimer = 0;
  let saving = Promise.resolve();
  // Revisions: every change bumps `rev`; the save state says which revision is on the server.
  let rev = 0;
  function autosave() {
    if (submitted) return;
    clearTimeout(saveTimer);
    rev += 1;
    root.dataset.rev = String(rev);
    saveState.textContent = "unsaved changes";
    saveTimer = window.setTimeout(() => {
      const draft = store.draft();
      const savingRev = rev;
      saving = call("PUT", `/api/v1/assignments/${assignmentId}/draft`, draft)
        .then(() => {
          savedFrame = draft.frame;
          saveState.dataset.rev = String(savingRev);
          if (savingRev !== rev) return;
          saveState.textContent = `saved ${new Date().toLocaleTimeString()}`;
          saveState.dataset.saved = String(Date.now());
        })
        .catch((e) => {
          saveState.textContent = `not saved: ${e.message}`;
        });
    }, 600);
  }
  store.subscribe((c) => {
    if (c.docChanged) autosave();
  });
  // Leaving (reload, close, crash of the tab's navigation): flush the draft and the playhead
  // with a request that outlives the page.
  let savedFrame = store.frame;
  window.addEventListener("pagehide", () => {
    if (submitted || (saveState.textContent !== "unsaved changes" && savedFrame === store.frame)) return;
    clearTimeout(saveTimer);
    savedFrame = store.frame;
    fetch(`/api/v1/assignments/${assignmentId}/draft`, {
      method: "PUT", keepalive: true, credentials: "same-origin",
      headers: { "Content-Type": "application/json" }, body: JSON.stringify(store.draft()),
    }).catch(() => {});
  });
  saveState.textContent = submitted ? "submitted" : view.draft ? "draft restored" : "new";

  // ----- submit -----
  const errors = $("submit-errors");
  // A rejection describes the record it judged: once the annotator changes it, the reasons
  // may be fixed, so the box says so instead of standing there stale.
  store.subscribe((c) => {
    if (!c.docChanged || errors.hidden || !errors.dataset.rejection) return;
    delete errors.dataset.rejection;
    errors.className = "alert warn";
    errors.textContent = "Changed since the quality gates' verdict: submit again to have them check it.";
  });
  /** Shows the reasons a submit was rejected by the quality gates. @param {any[]} gates */
  function showRejection(gates) {
    errors.dataset.rejection = "true";
    errors.hidden = false;
    errors.className = "alert error";
    errors.replaceChildren("Not accepted yet — the quality gates found:");
    const list = document.createElement("ul");
    for (const g of gates.filter((g) => !g.passed)) {
      const li = document.createElement("li");
      li.textContent = `${g.code.replaceAll("_", " ")}: ${g.detail}`;
      li.dataset.gate = g.code;
      list.append(li);
    }
    errors.append(list);
  }
  /** Submits; with `andNext`, an accepted submit goes straight on to the next assignment. */
  // The record a contradicting outcome was last shown for: Submit again with it confirms.
  let confirming = "";
  async function submit(andNext = false) {
    const f = store.doc.form;
    const missing = unsetFields(f);
    if (missing.length) {
      errors.hidden = false;
      errors.className = "alert error";
      errors.textContent = `Set before submitting: ${missing.join(", ")}.`;
      errors.dataset.unset = missing.join(",");
      return;
    }
    const odd = outcomeCheck(f);
    const key = JSON.stringify(store.record());
    if (odd && confirming !== key) {
      confirming = key;
      errors.hidden = false;
      errors.className = "alert warn";
      errors.textContent = `${odd}: submit again to confirm, or correct it.`;
      errors.dataset.confirm = "true";
      return;
    }
    delete errors.dataset.unset;
    delete errors.dataset.confirm;
    clearTimeout(saveTimer);
    await saving;
    // The gates judge what the page displayed: send the latest analytics first, the time
    // since the last edit as review.
    analytics.worked("review");
    await analytics.send(false);
    errors.hidden = true;
    try {
      const r = await call("POST", `/api/v1/assignments/${assignmentId}/submit`, store.record());
      if (r.status === "rejected") {
        saveState.textContent = "rejected by the quality gates";
        saveState.dataset.rejected = String(Date.now());
        showRejection(r.gates);
        return;
      }
      saveState.textContent = `submitted (${r.status})`;
      saveState.dataset.submitted = "true";
      readOnly();
      for (const id of ["submit", "submit-next", "skip-open"]) $(id).setAttribute("disabled", "");
      if (andNext) {
        const n = await call("POST", `/api/v1/projects/${root.dataset.project}/next`, {});
        location.assign(n ? `/annotate/${n.assignment.id}` : `/projects/${root.dataset.project}/queue?notice=empty`);
        return;
      }
      errors.hidden = false;
      errors.className = "alert ok";
      errors.textContent = "Submitted. ";
      const next = document.createElement("a");
      next.href = `/projects/${root.dataset.project}/queue`;
      next.textContent = "Back to the queue";
      errors.append(next);
    } catch (e) {
      errors.hidden = false;
      errors.className = "alert error";
      errors.textContent = e instanceof ApiError ? `${e.message}` : String(e);
    }
  }
  if (view.rejection) showRejection(view.rejection);
  if (view.returned) {
    const note = $("returned-note");
    note.hidden = false;
    note.textContent = `Sent back by ${view.returned.reviewer ?? "a reviewer"}: ${view.returned.comment}`;
  }
  // ----- flag and skip -----
  const skipDialog = /** @type {HTMLDialogElement} */ ($("skip-dialog"));
  const skipForm = /** @type {HTMLFormElement} */ ($("skip-form"));
  const skipError = $("skip-error");
  $("skip-open").addEventListener("click", () => skipDialog.showModal());
  $("skip-cancel").addEventListener("click", () => skipDialog.close());
  skipForm.addEventListener("submit", async (e) => {
    e.preventDefault();
    const reason = String(new FormData(skipForm).get("reason") ?? "");
    try {
      await call("POST", `/api/v1/assignments/${assignmentId}/skip`, { reason });
      location.assign(`/projects/${root.dataset.project}/queue?notice=skipped`);
    } catch (err) {
      skipError.hidden = false;
      skipError.textContent = err instanceof ApiError ? err.message : String(err);
    }
  });
  if (submitted) $("skip-open").setAttribute("disabled", "");

  const submitNext = () => submit(true);
  $("submit").addEventListener("click", () => submit());
  $("submit-next").addEventListener("click", submitNext);
  if (submitted) for (const id of ["submit", "submit-next"]) $(id).setAttribute("disabled", "");
  if (submitted) readOnly();

  // ----- keyboard -----
  const help = /** @type {HTMLDialogElement} */ ($("help"));
  $("help-button").addEventListener("click", () => help.showModal());
  const displayed = () => (painted >= 0 ? painted : store.frame);
  const hintEl = $("key-hint");
  let hintTimer = 0;
  const hint = (/** @type {string} */ text) => {
    hintEl.textContent = text;
    clearTimeout(hintTimer);
    hintTimer = window.setTimeout(() => { hintEl.textContent = ""; }, 5000);
  };
  const enlarge = (/** @type {number} */ i) => cameras.enlarge(i);
  // The detectors' suggestions, only when the protocol shows them to annotators (the API
  // refuses otherwise) and while the annotation can still change.
  const suggest = view.protocol.detectors?.suggestions_for_annotators && !submitted
    ? new SuggestPanel($("suggestions"), store, timeline)
    : null;
  if (suggest) {
    call("GET", `/api/v1/assignments/${assignmentId}/suggestions`)
      .then((body) => {
        suggest.set(body);
        root.dataset.suggestions = String(suggest.list.length);
      })
      .catch((e) => {
        root.dataset.suggestions = "error";
        hint(`suggestions unavailable: ${e.message ?? e}`);
      });
  }
  const submitNow = () => submit();
  const page = { store, root, help, gotoInput, enlarge, submit: submitNow, submitNext, displayed, hint, suggest };
  installKeys(keyBindings(page), help);

  cameras.prefetch(0, 48);
  schedule();
  root.dataset.ready = "true";
}

boot().catch((e) => {
  root.dataset.error = String(e);
  $("save-state").textContent = `could not load: ${e.message ?? e}`;
});
