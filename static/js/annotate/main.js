// @ts-check
/**
 * The annotate page: one frame-accurate timeline for every camera and sensor stream.
 * Wires the store (state and commands), the camera panels, the timeline, the plots, the
 * form, the keyboard, autosave, view analytics and submission.
 */

import { call, ApiError } from "./api.js";
import { Store } from "./store.js";
import { Cameras } from "./cameras.js";
import { Timeline } from "./timeline.js";
import { bindForm } from "./form.js";
import { installKeys, plain } from "./keys.js";
import { Analytics } from "./analytics.js";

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
  const submitted = view.assignment.status === "submitted";
  if (view.annotation) {
    store.restore({ segments: view.annotation.segments, events: view.annotation.events, form: view.annotation });
  } else if (view.draft) {
    store.restore(view.draft);
  }
  store.undoStack = [];

  const cameras = new Cameras($("cameras"), episode, alignment);
  const timeline = new Timeline(/** @type {HTMLCanvasElement} */ ($("timeline")), store, episode);
  const analytics = new Analytics(assignmentId);
  bindForm(/** @type {HTMLFormElement} */ ($("record")), store);
  /** @type {{setFrame(k: number): void} | null} */
  let plots = null;
  import("./plots.js")
    .then((m) => {
      plots = m.createPlots($("plots"), { episode, alignment, onSeek: (/** @type {number} */ k) => store.seek(k, "seek") });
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
  store.subscribe((why) => {
    // The position is known at once; the pictures follow on the next animation frame.
    readout.dataset.frame = String(store.frame);
    if (why === "step" || why === "seek") {
      stepStart = performance.now();
      timeline.follow();
      cameras.prefetch(store.frame - 16, store.frame + 32);
    }
    if (why === "seek") analytics.seek();
    schedule();
  });

  // ----- playback: every frame in order, in lockstep, never ahead of its pictures -----
  const playButton = $("play-button");
  let due = 0;
  function setPlaying(/** @type {boolean} */ on) {
    if (on && store.frame >= frames - 1) store.seek(0, "seek");
    store.playing = on;
    playButton.textContent = on ? "⏸" : "▶";
    analytics.playback(on, store.speed);
    if (on) {
      due = performance.now();
      requestAnimationFrame(playTick);
    }
  }
  function interval(/** @type {number} */ k) {
    const next = refTimes[Math.min(k + 1, frames - 1)] - refTimes[k];
    return (next > 0 ? next / 1e6 : 1000 / 30) / store.speed;
  }
  function playTick(/** @type {number} */ now) {
    if (!store.playing) return;
    cameras.prefetch(store.frame, store.frame + Math.ceil(48 * store.speed));
    if (now >= due) {
      const next = store.frame + 1;
      if (next >= frames) {
        setPlaying(false);
        return;
      }
      if (cameras.ready(next)) {
        if (now - due > interval(store.frame)) perf.late += 1;
        due = Math.max(due + interval(store.frame), now - interval(store.frame));
        store.seek(next, "play");
        perf.played += 1;
      } else {
        perf.stalls += 1;
      }
    }
    requestAnimationFrame(playTick);
  }

  // ----- commands -----
  const step = (/** @type {number} */ d) => store.seek(store.frame + d, "step");
  const speedSel = /** @type {HTMLSelectElement} */ ($("speed"));
  const speeds = [0.25, 0.5, 1, 1.5, 2];
  function setSpeed(/** @type {number} */ s) {
    store.speed = s;
    speedSel.value = String(s);
    if (store.playing) analytics.playback(true, s);
  }
  speedSel.addEventListener("change", () => setSpeed(Number(speedSel.value)));
  const gotoInput = /** @type {HTMLInputElement} */ ($("goto"));
  gotoInput.max = String(frames - 1);
  gotoInput.addEventListener("keydown", (e) => {
    if (e.key === "Enter") {
      e.preventDefault();
      store.seek(Number(gotoInput.value), "seek");
      gotoInput.blur();
    }
  });
  /** @type {Record<string, () => void>} */
  const commands = {
    start: () => store.seek(0, "seek"),
    end: () => store.seek(frames - 1, "seek"),
    back1: () => step(-1),
    back10: () => step(-10),
    fwd1: () => step(1),
    fwd10: () => step(10),
    play: () => setPlaying(!store.playing),
  };
  for (const b of root.querySelectorAll("[data-cmd]")) {
    b.addEventListener("click", () => commands[/** @type {HTMLElement} */ (b).dataset.cmd ?? ""]?.());
  }
  $("zoom-fit").addEventListener("click", () => timeline.fit());
  const laneLabel = $("lane-label");
  laneLabel.textContent = store.protocol.bimanual ? "lane: left arm (Tab switches)" : "lane: single";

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
  store.subscribe((why) => {
    if (why === "doc" || why === "form") autosave();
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
  /** Shows the reasons a submit was rejected by the quality gates. @param {any[]} gates */
  function showRejection(gates) {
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
  async function submit() {
    clearTimeout(saveTimer);
    await saving;
    // The gates judge what the page displayed: send the latest analytics first.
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
  $("submit").addEventListener("click", submit);
  if (submitted) ($("submit")).setAttribute("disabled", "");

  // ----- keyboard -----
  const help = /** @type {HTMLDialogElement} */ ($("help"));
  $("help-button").addEventListener("click", () => help.showModal());
  const phaseKeys = store.protocol.phases.slice(0, 9).map((phase, i) => ({
    keys: String(i + 1), label: `start phase "${phase}" at the playhead`,
    test: plain(String(i + 1)), run: () => store.startPhase(phase),
  }));
  const eventKeys = [["c", "first_contact"], ["g", "stable_grasp"], ["r", "release"]]
    .filter(([, t]) => store.protocol.events.includes(t))
    .map(([key, type]) => ({
      keys: key.toUpperCase(), label: `mark ${type.replace("_", " ")} at the playhead`,
      test: plain(key), run: () => store.markEvent(type),
    }));
  const ctrl = (/** @type {string} */ k, shift = false) => (/** @type {KeyboardEvent} */ e) =>
    (e.ctrlKey || e.metaKey) && e.key.toLowerCase() === k && e.shiftKey === shift;
  installKeys([
    { keys: "→", label: "next frame", test: plain("ArrowRight"), run: () => step(1) },
    { keys: "←", label: "previous frame", test: plain("ArrowLeft"), run: () => step(-1) },
    { keys: "Shift+→", label: "forward 10 frames", test: plain("ArrowRight", true), run: () => step(10) },
    { keys: "Shift+←", label: "back 10 frames", test: plain("ArrowLeft", true), run: () => step(-10) },
    { keys: "Home", label: "first frame", test: plain("Home"), run: commands.start },
    { keys: "End", label: "last frame", test: plain("End"), run: commands.end },
    { keys: "Space", label: "play / pause", test: plain(" "), run: commands.play },
    { keys: "- / =", label: "slower / faster (0.25× to 2×)", test: (e) => e.key === "-" || e.key === "=",
      run: () => {}, },
    { keys: "F", label: "go to frame…", test: plain("f"), run: () => gotoInput.focus() },
    ...phaseKeys,
    { keys: "B", label: "split the segment at the playhead", test: plain("b"), run: () => store.split() },
    { keys: "[", label: "start the segment here", test: plain("["), run: () => store.trim("start") },
    { keys: "]", label: "end the segment here (this frame is its last)", test: plain("]"), run: () => store.trim("end") },
    { keys: "Delete", label: "delete the segment at the playhead", test: (e) => e.key === "Delete" || e.key === "Backspace",
      run: () => store.deleteSegment() },
    ...eventKeys,
    ...(store.protocol.bimanual ? [{ keys: "Tab", label: "switch arm lane", test: plain("Tab"), run: () => {
      store.arm = store.arm === "left" ? "right" : "left";
      laneLabel.textContent = `lane: ${store.arm} arm (Tab switches)`;
      store.emit("doc");
    } }] : []),
    { keys: "S", label: "outcome: success", test: plain("s"), run: () => store.setForm({ success: true }) },
    { keys: "P", label: "partial credit slider (arrows, Home/End; Esc back)", test: plain("p"),
      run: () => /** @type {HTMLElement} */ (root.querySelector("input[name=score]")).focus() },
    { keys: "I", label: "write the instruction (Esc back)", test: plain("i"),
      run: () => /** @type {HTMLElement} */ (root.querySelector("textarea[name=instruction]")).focus() },
    { keys: "X", label: "outcome: failure", test: plain("x"), run: () => store.setForm({ success: false }) },
    { keys: "Alt+1…4", label: "enlarge camera 1–4 (again to restore)", test: (e) => e.altKey && /^[1-4]$/.test(e.key),
      run: () => {} },
    { keys: "Ctrl+Z", label: "undo a mark", test: ctrl("z"), run: () => store.undo() },
    { keys: "Ctrl+Shift+Z / Ctrl+Y", label: "redo", test: (e) => ctrl("z", true)(e) || ctrl("y")(e), run: () => store.redo() },
    { keys: "Ctrl+Enter", label: "submit", test: (e) => (e.ctrlKey || e.metaKey) && e.key === "Enter", run: submit, always: true },
    { keys: "?", label: "this help", test: (e) => e.key === "?", run: () => help.showModal() },
    { keys: "Esc", label: "leave a form field (give the keys back to the timeline)", test: () => false, run: () => {} },
  ], help);
  // Keys whose action needs the event itself.
  document.addEventListener("keydown", (e) => {
    const t = /** @type {HTMLElement} */ (e.target);
    if (t instanceof HTMLTextAreaElement || t instanceof HTMLSelectElement
      || (t instanceof HTMLInputElement && !["radio", "checkbox", "button"].includes(t.type))) return;
    if (e.altKey && /^[1-4]$/.test(e.key)) cameras.enlarge(Number(e.key) - 1);
    if (e.key === "-" || e.key === "=") {
      const i = speeds.indexOf(store.speed) + (e.key === "=" ? 1 : -1);
      setSpeed(speeds[Math.max(0, Math.min(speeds.length - 1, i))]);
    }
  });

  cameras.prefetch(0, 48);
  schedule();
  root.dataset.ready = "true";
}

boot().catch((e) => {
  root.dataset.error = String(e);
  $("save-state").textContent = `could not load: ${e.message ?? e}`;
});
