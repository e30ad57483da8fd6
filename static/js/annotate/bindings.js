// @ts-check
/**
 * The annotate page's inputs as commands: the transport buttons and the key table. Every
 * binding dispatches to the store, except the few that move focus, enlarge a camera or open
 * the help (view-only matters the store does not hold).
 */

import { plain, ctrl, isTyping } from "./keys.js";

/**
 * The transport buttons' commands, by their `data-cmd`.
 * @param {import("./store.js").Store} store
 * @returns {Record<string, import("./store.js").Command>}
 */
export function transportCommands(store) {
  return {
    start: { type: "seek", frame: 0 },
    end: { type: "seek", frame: store.frames - 1 },
    back1: { type: "step", by: -1 },
    back10: { type: "step", by: -10 },
    fwd1: { type: "step", by: 1 },
    fwd10: { type: "step", by: 10 },
    play: { type: "togglePlay" },
  };
}

/**
 * The frame typed into "go to frame": a whole number from 0 to `frames - 1`, or why not.
 * @param {string} text
 * @param {number} frames
 * @returns {{ frame: number } | { error: string }}
 */
export function parseFrame(text, frames) {
  const t = text.trim();
  const range = `a frame from 0 to ${frames - 1}`;
  if (!/^\d+$/.test(t)) return { error: t === "" ? `type ${range}` : `"${t}" is not ${range}` };
  const k = Number(t);
  return k < frames ? { frame: k } : { error: `${k} is past the last frame; type ${range}` };
}

/** A binding test no key passes: the help overlay's rows for the mouse. */
const never = () => false;

/** The event keys, by event type. */
const EVENT_KEYS = [["c", "first_contact"], ["g", "stable_grasp"], ["r", "release"]];

/**
 * Every key of the page, in the order the help overlay lists them.
 * @param {{
 *   store: import("./store.js").Store,
 *   root: HTMLElement,
 *   help: HTMLDialogElement,
 *   gotoInput: HTMLInputElement,
 *   enlarge: (camera: number) => void,
 *   submit: () => void,
 *   submitNext: () => void,
 *   displayed: () => number,
 *   hint: (text: string) => void,
 *   suggest?: {acceptNearest(): string, acceptAll(): string} | null,
 * }} page  `displayed`: the frame on screen (during playback the store's frame can be one
 *   ahead of the pictures until the next animation frame paints it)
 * @returns {import("./keys.js").Binding[]}
 */
export function keyBindings({ store, root, help, gotoInput, enlarge, submit, submitNext, displayed, hint, suggest = null }) {
  const send = (/** @type {import("./store.js").Command} */ cmd) => () => {
    store.dispatch(cmd);
  };
  // A mark during playback pauses first and lands on the frame the annotator sees.
  const act = (/** @type {() => void} */ fn) => () => {
    if (store.readOnly) return hint("read-only: this annotation was accepted");
    if (store.playing) {
      const k = displayed();
      store.dispatch({ type: "pause" });
      store.dispatch({ type: "seek", frame: k });
    }
    fn();
  };
  const mark = (/** @type {import("./store.js").Command} */ cmd) => act(() => store.dispatch(cmd));
  // A segment edit that finds no segment to act on says so instead of doing nothing silently.
  const onSegment = (/** @type {import("./store.js").Command} */ cmd, /** @type {string} */ what) => () => {
    const before = JSON.stringify(store.record().segments);
    mark(cmd)();
    if (!store.readOnly && JSON.stringify(store.record().segments) === before) {
      hint(`${what}: no segment under the playhead at frame ${store.frame}; start one with a phase key (1–9)`);
    }
  };
  const t = transportCommands(store);
  const focus = (/** @type {string} */ selector) => () => /** @type {HTMLElement} */ (root.querySelector(selector)).focus();
  const phaseKeys = store.protocol.phases.slice(0, 9).map((phase, i) => ({
    keys: String(i + 1), label: `start phase "${phase}" at the playhead`,
    test: plain(String(i + 1)), run: mark({ type: "startPhase", phase }),
  }));
  const eventKeys = EVENT_KEYS
    .filter(([, type]) => store.protocol.events.includes(type))
    .map(([key, type]) => ({
      keys: key.toUpperCase(), label: `mark ${type.replace("_", " ")} at the playhead`,
      test: plain(key), run: mark({ type: "markEvent", event: type }),
    }));
  // The detectors' suggestions, when the protocol shows them: accepting is a mark like the others.
  const suggestKeys = suggest
    ? [
      { keys: "A", label: "accept the detector's suggestion nearest the playhead (this lane)", test: plain("a"),
        run: act(() => hint(suggest.acceptNearest())) },
      { keys: "Shift+A", label: "accept every pending suggestion", test: plain("A", true),
        run: act(() => hint(suggest.acceptAll())) },
    ]
    : [];
  return [
    { keys: "→", label: "next frame", test: plain("ArrowRight"), run: send(t.fwd1) },
    { keys: "←", label: "previous frame", test: plain("ArrowLeft"), run: send(t.back1) },
    { keys: "Shift+→", label: "forward 10 frames", test: plain("ArrowRight", true), run: send(t.fwd10) },
    { keys: "Shift+←", label: "back 10 frames", test: plain("ArrowLeft", true), run: send(t.back10) },
    { keys: "Home", label: "first frame", test: plain("Home"), run: send(t.start) },
    { keys: "End", label: "last frame", test: plain("End"), run: send(t.end) },
    { keys: "Space", label: "play / pause", test: plain(" "), run: send(t.play) },
    { keys: "- / =", label: "slower / faster (0.25× to 2×)", test: (e) => e.key === "-" || e.key === "=",
      run: (e) => store.dispatch({ type: "changeSpeed", by: e.key === "=" ? 1 : -1 }) },
    { keys: "F", label: "go to frame… (type it, Enter)", test: plain("f"),
      run: () => { gotoInput.focus(); gotoInput.select(); } },
    ...phaseKeys,
    { keys: "B", label: "split the segment at the playhead", test: plain("b"), run: onSegment({ type: "split" }, "B (split)") },
    { keys: "[", label: "start the segment here", test: plain("["), run: onSegment({ type: "trim", edge: "start" }, "[ (start here)") },
    { keys: "]", label: "end the segment here (this frame is its last)", test: plain("]"),
      run: onSegment({ type: "trim", edge: "end" }, "] (end here)") },
    { keys: "Delete", label: "delete the segment at the playhead", test: (e) => e.key === "Delete" || e.key === "Backspace",
      run: onSegment({ type: "deleteSegment" }, "Delete") },
    ...eventKeys,
    ...suggestKeys,
    ...(store.protocol.bimanual
      ? [{ keys: "Tab", label: "switch arm lane", test: plain("Tab"), run: send({ type: "switchArm" }) }]
      : []),
    { keys: "S", label: "outcome: success", test: plain("s"), run: send({ type: "setForm", patch: { success: true } }) },
    { keys: "P", label: "partial credit slider (arrows, Home/End; Esc back)", test: plain("p"), run: focus("input[name=score]") },
    { keys: "K", label: "confidence slider (arrows, Home/End; Esc back)", test: plain("k"), run: focus("input[name=confidence]") },
    { keys: "D", label: "difficulty slider (arrows, Home/End; Esc back)", test: plain("d"), run: focus("input[name=difficulty]") },
    { keys: "I", label: "write the instruction (Esc back)", test: plain("i"), run: focus("textarea[name=instruction]") },
    { keys: "X", label: "outcome: failure", test: plain("x"), run: send({ type: "setForm", patch: { success: false } }) },
    { keys: "Alt+1…4", label: "enlarge camera 1–4 (again to restore)", test: (e) => e.altKey && /^[1-4]$/.test(e.key),
      run: (e) => enlarge(Number(e.key) - 1) },
    { keys: "Ctrl+Z", label: "undo a mark", test: ctrl("z"), run: send({ type: "undo" }) },
    { keys: "Ctrl+Shift+Z / Ctrl+Y", label: "redo", test: (e) => ctrl("z", true)(e) || ctrl("y")(e), run: send({ type: "redo" }) },
    { keys: "Ctrl+Shift+Enter", label: "submit and go on to the next episode",
      test: (e) => (e.ctrlKey || e.metaKey) && e.shiftKey && e.key === "Enter", run: submitNext, always: true },
    { keys: "Ctrl+Enter", label: "submit", test: (e) => (e.ctrlKey || e.metaKey) && !e.shiftKey && e.key === "Enter",
      run: submit, always: true },
    // Help rows only (no key matches them): the wheel is the timeline's and the plots' (wheel.js).
    { keys: "Ctrl+wheel", label: "zoom the timeline or the plots at the pointer (a trackpad pinch too); the plain wheel scrolls",
      test: never, run: () => {} },
    { keys: "Shift+wheel", label: "pan the timeline or the plots (a sideways wheel or swipe too)", test: never, run: () => {} },
    { keys: "?", label: "this help", test: (e) => e.key === "?", run: () => help.showModal() },
    { keys: "Esc", label: "leave a form field (give the keys back to the timeline)",
      test: (e) => e.key === "Escape" && isTyping(e.target), always: true, keepDefault: true,
      run: (e) => /** @type {HTMLElement} */ (e.target).blur() },
  ];
}
