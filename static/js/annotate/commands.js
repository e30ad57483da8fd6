// @ts-check
/**
 * The store's vocabulary: the commands the page sends to `store.dispatch`, the `Change` it
 * answers with, and the small pure rules the reducer applies (how the timeline follows the
 * playhead, when an edit takes an undo step). Modelled on rerun's `TimeControlCommand` and
 * the response that says what changed.
 */

/**
 * @typedef {import("./doc.js").Segment} Segment
 * @typedef {import("./doc.js").MarkEvent} MarkEvent
 * @typedef {import("./doc.js").Form} Form
 * @typedef {{min: number, max: number}} Window  a time window in fractional reference frames
 * @typedef {"timeline" | "plots"} WindowName
 */

/**
 * Every command the page sends. `record` on a move: take an undo step first (the first move of
 * a drag; the later moves of the same drag join it). `at` on typing: a `performance.now()` time.
 * @typedef {{type: "seek", frame: number}
 *   | {type: "step", by: number}
 *   | {type: "advance"}
 *   | {type: "play"} | {type: "pause"} | {type: "togglePlay"}
 *   | {type: "setSpeed", speed: number}
 *   | {type: "changeSpeed", by: number}
 *   | {type: "switchArm"}
 *   | {type: "setView", window: WindowName, min: number, max: number}
 *   | {type: "startPhase", phase: string}
 *   | {type: "split"}
 *   | {type: "deleteSegment"}
 *   | {type: "removeSegment", segment: Readonly<Segment>}
 *   | {type: "trim", edge: "start" | "end"}
 *   | {type: "moveBoundary", segment: Readonly<Segment>, edge: "start" | "end", frame: number, record: boolean}
 *   | {type: "markEvent", event: string}
 *   | {type: "moveEvent", event: Readonly<MarkEvent>, frame: number, record: boolean}
 *   | {type: "deleteEvent", event: Readonly<MarkEvent>}
 *   | {type: "accept", events: Readonly<MarkEvent>[], phases: {phase: string, frame: number, arm: string | null}[]}
 *   | {type: "setForm", patch: Partial<Form>}
 *   | {type: "typeInstruction", text: string, at: number}
 *   | {type: "undo"} | {type: "redo"}
 *   | {type: "load", draft: any}} Command
 */

/**
 * What a command changed. `frameChanged` says how the playhead moved: `"seek"` (a jump: scrub,
 * Home/End, go-to, a click on a mark; the view analytics count these), `"step"` (±1/±10),
 * `"play"` (playback advancing), `"load"` (a restored draft). `marksChanged` implies `docChanged`.
 * `command` is the command that made the change (the view analytics attribute time by it).
 * @typedef {{
 *   frameChanged: null | "seek" | "step" | "play" | "load",
 *   playingChanged: boolean, speedChanged: boolean, armChanged: boolean,
 *   viewChanged: WindowName[], docChanged: boolean, marksChanged: boolean,
 *   command: Command | null,
 * }} Change
 */

/** Playback speeds, slowest first (`-` and `=` walk this list). */
export const SPEEDS = [0.25, 0.5, 1, 1.5, 2];
/** Undo steps kept. */
export const UNDO_DEPTH = 500;
/** Typing after a pause this long (ms) starts a new undo step; faster typing joins the last one. */
export const TYPING_PAUSE_MS = 1000;

/**
 * When an edit takes an undo step: `ifChanged` (a plain edit), `always` (the first move of a
 * drag), `never` (the later moves of a drag, which join its step).
 * @typedef {"ifChanged" | "always" | "never"} UndoStep
 */

/**
 * @param {boolean} first  the first move of a drag
 * @returns {UndoStep}
 */
export function drag(first) {
  return first ? "always" : "never";
}

/** @returns {Change} */
export function noChange() {
  return {
    frameChanged: null, playingChanged: false, speedChanged: false, armChanged: false,
    viewChanged: [], docChanged: false, marksChanged: false, command: null,
  };
}

/** @param {Change} c */
export function changedAnything(c) {
  return c.frameChanged !== null || c.playingChanged || c.speedChanged || c.armChanged
    || c.viewChanged.length > 0 || c.docChanged;
}

/**
 * The timeline window after the playhead moved to `k`: unchanged while `k` is inside it,
 * otherwise the same span with `k` at a fifth of its width.
 * @param {Window} view
 * @param {number} k
 * @param {number} frames
 * @returns {Window}
 */
export function follow(view, k, frames) {
  const span = view.max - view.min;
  if (k >= view.min && k < view.max - 0.5) return view;
  const min = Math.max(0, Math.min(frames - span, k - span * 0.2));
  return { min, max: min + span };
}
