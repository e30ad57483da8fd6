// @ts-check
/**
 * The reviewer's player on the reconcile page: the annotate page's cameras, transport and
 * plots, with a timeline of both annotators' lanes whose differences are markers to jump to
 * (N / P), each jump also lighting up the form row it is about. The page works without this
 * script (the server-rendered SVG lanes, the difference list and the form); the script adds
 * the player and hides the SVG. Everything the server decided (the marks, the difference list)
 * comes from `data-player`; the episode's media come from the same API the annotate page uses.
 * The store is the annotate page's, locked: it holds the playhead and the windows, no marks.
 */

import { call } from "../annotate/api.js";
import { Store } from "../annotate/store.js";
import { Cameras } from "../annotate/cameras.js";
import { startPlayback } from "../annotate/playback.js";
import { installKeys, plain, isTyping } from "../annotate/keys.js";
import { transportCommands } from "../annotate/bindings.js";
import { Lanes } from "./lanes.js";
import { nextDiff, prevDiff, diffSpan, reveal } from "./diffs.js";

// The reconcile page's `#reconcile`, or the episode page's `#episode`: whichever carries the data.
const root = /** @type {HTMLElement} */ (document.querySelector("[data-player]"));
const $ = (/** @type {string} */ id) => /** @type {HTMLElement} */ (document.getElementById(id));

/** @typedef {import("./diffs.js").Difference} Difference */

async function boot() {
  /** @type {{episode: number, names: string[], protocol: import("../annotate/store.js").Protocol,
   *   marks: import("./diffs.js").Marks[], differences: Difference[]}} */
  const data = JSON.parse(root.dataset.player ?? "{}");
  const [episode, alignment] = await Promise.all([
    call("GET", `/api/v1/episodes/${data.episode}`),
    call("GET", `/api/v1/episodes/${data.episode}/alignment`),
  ]);
  const frames = episode.frame_count;
  const store = new Store(frames, data.protocol);
  // The reviewer watches; nothing on this page edits marks.
  store.lock();
  const cameras = new Cameras($("cameras"), episode, alignment);
  const canvas = /** @type {HTMLCanvasElement} */ ($("lanes"));
  canvas.hidden = false;
  $("lanes-fallback").hidden = true;
  $("transport").hidden = false;
  const lanes = new Lanes(canvas, store, data, (i) => jump(i));
  /** @type {{setFrame(k: number): void} | null} */
  let plots = null;
  import("../annotate/plots.js")
    .then((m) => {
      plots = m.createPlots($("plots"), { episode, alignment, store });
      plots?.setFrame(store.frame);
    })
    .catch((e) => {
      $("plots").textContent = `Plots unavailable: ${e}`;
    });

  // ----- painting: one rAF callback, when the frame changed or its pictures arrived -----
  const readout = $("frame-readout");
  readout.hidden = false;
  const refTimes = alignment.frame_t_ns;
  function render() {
    const k = store.frame;
    const all = cameras.paint(k);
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
  store.subscribe((c) => {
    if (!c.frameChanged) return;
    readout.dataset.frame = String(store.frame);
    if (c.frameChanged !== "play") cameras.prefetch(store.frame - 16, store.frame + 32);
    schedule();
  });

  // ----- transport -----
  startPlayback({ store, cameras, frameTimes: refTimes, perf: { played: 0, late: 0, stalls: 0 } });
  const playButton = $("play-button");
  const speedSel = /** @type {HTMLSelectElement} */ ($("speed"));
  store.subscribe((c) => {
    if (c.playingChanged) {
      playButton.dataset.playing = String(store.playing);
      playButton.setAttribute("aria-label", store.playing ? "Pause" : "Play");
    }
    if (c.speedChanged) speedSel.value = String(store.speed);
  });
  speedSel.addEventListener("change", () => store.dispatch({ type: "setSpeed", speed: Number(speedSel.value) }));
  const transport = transportCommands(store);
  for (const b of root.querySelectorAll("[data-cmd]")) {
    const cmd = transport[/** @type {HTMLElement} */ (b).dataset.cmd ?? ""];
    if (cmd) b.addEventListener("click", () => store.dispatch(cmd));
  }

  // ----- differences: jump, highlight the marker, the list item and the form row -----
  const diffs = data.differences;
  const items = [...root.querySelectorAll("#diff-list li")];
  const state = $("player-state");
  const side = /** @type {HTMLElement} */ (root.querySelector(".rec-side"));
  /** @type {number | null} */
  let current = null;
  /** @param {number} i */
  function jump(i) {
    const d = diffs[i];
    if (!d) return;
    current = i;
    if (store.playing) store.dispatch({ type: "pause" });
    store.dispatch({ type: "seek", frame: d.frame });
    const [lo, hi] = diffSpan(d);
    const w = reveal(store.views.timeline, lo, hi, frames);
    store.dispatch({ type: "setView", window: "timeline", min: w.min, max: w.max });
    lanes.highlight(i);
    items.forEach((li, j) => li.toggleAttribute("aria-current", j === i));
    for (const tr of root.querySelectorAll("tr.jumped")) tr.classList.remove("jumped");
    const row = document.getElementById(`row-${d.field}`);
    row?.classList.add("jumped");
    // Beside the player the form scrolls on its own; stacked under it (a narrow window),
    // scrolling to the row would carry the player off the screen at every jump.
    if (row && getComputedStyle(side).position === "sticky") row.scrollIntoView({ block: "nearest" });
    // The list scrolls to its item by itself (scrollIntoView would scroll the page too).
    const li = items[i];
    const box = li?.parentElement;
    if (li && box) {
      const [lr, ir] = [box.getBoundingClientRect(), li.getBoundingClientRect()];
      if (ir.top < lr.top || ir.bottom > lr.bottom) box.scrollTop += ir.top - lr.top - (lr.height - ir.height) / 2;
    }
    state.textContent = `difference ${i + 1} of ${diffs.length}: ${d.detail}`;
    root.dataset.diff = String(i);
  }
  /** @param {1 | -1} dir */
  function step(dir) {
    const i = (dir > 0 ? nextDiff : prevDiff)(diffs, store.frame, current);
    if (i === null) {
      state.textContent = diffs.length === 0 ? "no differences to jump to"
        : `no ${dir > 0 ? "later" : "earlier"} difference (${diffs.length} in all)`;
      return;
    }
    jump(i);
  }
  items.forEach((li, i) => {
    // The frame number becomes the jump button; the list stays plain text without the script.
    const label = li.querySelector(".diff-frame");
    const button = document.createElement("button");
    button.type = "button";
    button.className = "link diff-jump";
    button.textContent = `frame ${label?.textContent ?? diffs[i]?.frame}`;
    button.addEventListener("click", () => jump(i));
    label?.replaceWith(button);
  });
  $("next-diff").addEventListener("click", () => step(1));
  $("prev-diff").addEventListener("click", () => step(-1));

  // ----- keys: the annotate page's playback keys, and N / P for the differences -----
  const help = /** @type {HTMLDialogElement} */ ($("help"));
  const send = (/** @type {import("../annotate/store.js").Command} */ cmd) => () => {
    store.dispatch(cmd);
  };
  // In the forms, arrows and Space keep their own meaning (choose a radio, press a button).
  const player = (/** @type {(e: KeyboardEvent) => boolean} */ test) => (/** @type {KeyboardEvent} */ e) =>
    !(e.target instanceof Element && e.target.closest("form")) && test(e);
  installKeys([
    { keys: "N", label: "next difference (the playhead jumps to it, its form row lights up)", test: plain("n"), run: () => step(1) },
    { keys: "P", label: "previous difference", test: plain("p"), run: () => step(-1) },
    { keys: "→", label: "next frame", test: player(plain("ArrowRight")), run: send(transport.fwd1) },
    { keys: "←", label: "previous frame", test: player(plain("ArrowLeft")), run: send(transport.back1) },
    { keys: "Shift+→", label: "forward 10 frames", test: player(plain("ArrowRight", true)), run: send(transport.fwd10) },
    { keys: "Shift+←", label: "back 10 frames", test: player(plain("ArrowLeft", true)), run: send(transport.back10) },
    { keys: "Home", label: "first frame", test: player(plain("Home")), run: send(transport.start) },
    { keys: "End", label: "last frame", test: player(plain("End")), run: send(transport.end) },
    { keys: "Space", label: "play / pause", test: player(plain(" ")), run: send(transport.play) },
    { keys: "- / =", label: "slower / faster (0.25× to 2×)", test: player((e) => e.key === "-" || e.key === "="),
      run: (e) => store.dispatch({ type: "changeSpeed", by: e.key === "=" ? 1 : -1 }) },
    { keys: "0", label: "zoom the timeline out to the whole episode", test: plain("0"), run: () => lanes.fit() },
    { keys: "Alt+1…4", label: "enlarge camera 1–4 (again to restore)", test: (e) => e.altKey && /^[1-4]$/.test(e.key),
      run: (e) => cameras.enlarge(Number(e.key) - 1) },
    { keys: "?", label: "this help", test: (e) => e.key === "?", run: () => help.showModal() },
    { keys: "Esc", label: "leave a form field (give the keys back to the player)",
      test: (e) => e.key === "Escape" && isTyping(e.target), always: true, keepDefault: true,
      run: (e) => /** @type {HTMLElement} */ (e.target).blur() },
  ], help);

  cameras.prefetch(0, 48);
  schedule();
  root.dataset.ready = "true";
}

boot().catch((e) => {
  root.dataset.error = String(e);
  $("player-state").textContent = `player unavailable: ${e.message ?? e}`;
});
