// @ts-check
/**
 * The annotate page's state, and the one way to change it: `dispatch(command)`.
 *
 * The store owns everything the page's parts share: the playhead (`frame`, the integer
 * reference-camera frame index, canonical everywhere), playback (`playing`, `speed`), the active
 * lane (`arm`), the two time windows (`views.timeline`, `views.plots`) and the document (marks and
 * form, with undo/redo). Modules read its getters and send commands; none writes a field. Every
 * `dispatch` returns a `Change` saying what moved (`frameChanged`, `docChanged`, `viewChanged`, …),
 * and the same `Change` goes to every subscriber when anything did, as rerun's
 * `TimeControlCommand` and its response do. A command that changes nothing returns an empty
 * `Change`, takes no undo step and notifies no one.
 *
 * Two windows, deliberately: the timeline is the editing surface (zoomed to single frames to
 * place a boundary, and it follows the playhead on a step or seek), while the plots keep the
 * context the annotator chose (the whole grasp, say) and never scroll under them. Sharing one
 * window would make every frame-level zoom of the timeline throw away the plots' view.
 * Each window is clamped by the module that draws it (its limits are its own); the store
 * only refuses empty or non-finite ones.
 */

import * as edits from "./doc.js";
import { noChange, changedAnything, follow, drag, SPEEDS, UNDO_DEPTH, TYPING_PAUSE_MS } from "./commands.js";

/**
 * @typedef {import("./doc.js").Segment} Segment
 * @typedef {import("./doc.js").MarkEvent} MarkEvent
 * @typedef {import("./doc.js").Form} Form
 * @typedef {import("./doc.js").Doc} Doc
 * @typedef {{readonly segments: readonly Readonly<Segment>[], readonly events: readonly Readonly<MarkEvent>[],
 *   readonly form: Readonly<Omit<Form, "metadata">> & {readonly metadata: Readonly<Record<string, unknown>>}}} DocView
 *   the document as other modules see it: read-only
 * @typedef {{phases: string[], events: string[], bimanual: boolean, vocabulary?: any, metadata_fields?: any[],
 *   detectors?: {suggestions_for_annotators?: boolean} | null}} Protocol
 * @typedef {import("./commands.js").Window} Window
 * @typedef {import("./commands.js").WindowName} WindowName
 * @typedef {import("./commands.js").Command} Command
 * @typedef {import("./commands.js").Change} Change
 * @typedef {import("./commands.js").UndoStep} UndoStep
 */

export class Store {
  #frame = 0;
  #readOnly = false;
  #playing = false;
  #speed = 1;
  /** @type {string | null} */
  #arm;
  /** @type {Record<WindowName, Window>} */
  #views;
  /** @type {Doc} */
  #doc = edits.emptyDoc();
  /** @type {string[]} */
  #undo = [];
  /** @type {string[]} */
  #redo = [];
  /** When the instruction was last typed into, if typing is the latest undo step. */
  #typedAt = -Infinity;
  /** @type {Set<(change: Change) => void>} */
  #listeners = new Set();

  /**
   * @param {number} frames  reference-camera frame count
   * @param {Protocol} protocol
   */
  constructor(frames, protocol) {
    /** @readonly */
    this.frames = frames;
    /** @readonly */
    this.protocol = protocol;
    this.#arm = protocol.bimanual ? "left" : null;
    this.#views = { timeline: { min: 0, max: frames }, plots: { min: 0, max: Math.max(1, frames - 1) } };
  }

  /** An accepted annotation: the document no longer changes (playback and seeking still work). */
  lock() { this.#readOnly = true; }
  get readOnly() { return this.#readOnly; }
  get frame() { return this.#frame; }
  get playing() { return this.#playing; }
  get speed() { return this.#speed; }
  get arm() { return this.#arm; }
  /** @returns {Readonly<Record<WindowName, Readonly<Window>>>} */
  get views() { return this.#views; }
  /** @returns {DocView} */
  get doc() { return this.#doc; }
  get canUndo() { return this.#undo.length > 0; }
  get canRedo() { return this.#redo.length > 0; }

  /**
   * Calls `fn` with every `Change` that changed something. Returns the unsubscribe function.
   * @param {(change: Change) => void} fn
   */
  subscribe(fn) {
    this.#listeners.add(fn);
    return () => this.#listeners.delete(fn);
  }

  /**
   * Applies one command, tells the subscribers what changed, and returns it.
   * @param {Command} cmd
   * @returns {Change}
   */
  dispatch(cmd) {
    const c = noChange();
    c.command = cmd;
    this.#apply(cmd, c);
    if (changedAnything(c)) for (const fn of this.#listeners) fn(c);
    return c;
  }

  /** @param {number} k */
  clamp(k) {
    return Math.max(0, Math.min(this.frames - 1, Math.round(k)));
  }

  /** Segments of the active lane, sorted by start. */
  lane() {
    return edits.lane(this.#doc, this.#arm);
  }

  /** @param {number} k  the active lane's segment holding frame k */
  segmentAt(k) {
    return edits.segmentAt(this.#doc, this.#arm, k);
  }

  /** The record as the API takes it. */
  record() {
    return edits.toRecord(this.#doc);
  }

  /** What autosave stores: the document and where the playhead was. */
  draft() {
    return { ...this.#doc, frame: this.#frame };
  }

  // ----- the reducer -----

  /**
   * @param {Command} cmd
   * @param {Change} c  filled in with what changed
   */
  #apply(cmd, c) {
    switch (cmd.type) {
      case "seek": return this.#seek(cmd.frame, "seek", c);
      case "step": return this.#seek(this.#frame + cmd.by, "step", c);
      case "advance":
        if (this.#frame + 1 >= this.frames) return this.#setPlaying(false, c);
        return this.#seek(this.#frame + 1, "play", c);
      case "play": return this.#setPlaying(true, c);
      case "pause": return this.#setPlaying(false, c);
      case "togglePlay": return this.#setPlaying(!this.#playing, c);
      case "setSpeed": return this.#setSpeed(cmd.speed, c);
      case "changeSpeed": {
        const i = SPEEDS.indexOf(this.#speed) + cmd.by;
        return this.#setSpeed(SPEEDS[Math.max(0, Math.min(SPEEDS.length - 1, i))], c);
      }
      case "switchArm":
        if (!this.protocol.bimanual) return;
        this.#arm = this.#arm === "left" ? "right" : "left";
        c.armChanged = true;
        return;
      case "setView": return this.#setView(cmd.window, { min: cmd.min, max: cmd.max }, c);
      case "startPhase": return this.#edit(c, (d) => edits.startPhase(d, this.#cursor(), cmd.phase));
      case "split": return this.#edit(c, (d) => edits.split(d, this.#cursor()));
      case "deleteSegment": return this.#edit(c, (d) => edits.removeSegment(d, this.segmentAt(this.#frame)));
      case "removeSegment": return this.#edit(c, (d) => edits.removeSegment(d, cmd.segment));
      case "trim": return this.#edit(c, (d) => edits.trim(d, this.#cursor(), cmd.edge));
      // A drag is one undo step: its first move takes it (even when it does not move yet),
      // the later moves (record: false) join it.
      case "moveBoundary":
        return this.#edit(c, (d) => edits.moveBoundary(d, this.frames, cmd.segment, cmd.edge, cmd.frame), drag(cmd.record));
      case "markEvent": return this.#edit(c, (d) => edits.markEvent(d, this.#cursor(), cmd.event));
      case "moveEvent":
        return this.#edit(c, (d) => edits.moveEvent(d, cmd.event, this.clamp(cmd.frame)), drag(cmd.record));
      case "deleteEvent": return this.#edit(c, (d) => edits.deleteEvent(d, cmd.event));
      // Detector suggestions, one or all at once: one undo step.
      case "accept": return this.#edit(c, (d) => edits.accept(d, this.frames, cmd.events, cmd.phases));
      case "setForm": return this.#edit(c, (d) => edits.setForm(d, cmd.patch), "ifChanged", false);
      case "typeInstruction": return this.#typeInstruction(cmd.text, cmd.at, c);
      case "undo": return this.#travel(this.#undo, this.#redo, c);
      case "redo": return this.#travel(this.#redo, this.#undo, c);
      case "load": return this.#load(cmd.draft, c);
    }
  }

  /**
   * @param {number} k
   * @param {"seek" | "step" | "play"} how
   * @param {Change} c
   */
  #seek(k, how, c) {
    const next = this.clamp(k);
    if (next === this.#frame) return;
    this.#frame = next;
    c.frameChanged = how;
    // The timeline keeps a stepped or sought playhead in view; during playback it stays put.
    if (how !== "play") this.#setView("timeline", follow(this.#views.timeline, next, this.frames), c);
  }

  /**
   * @param {boolean} on
   * @param {Change} c
   */
  #setPlaying(on, c) {
    if (on === this.#playing) return;
    // Play at the last frame starts over.
    if (on && this.#frame >= this.frames - 1) this.#seek(0, "seek", c);
    this.#playing = on;
    c.playingChanged = true;
  }

  /**
   * @param {number} speed
   * @param {Change} c
   */
  #setSpeed(speed, c) {
    if (!(speed > 0) || !Number.isFinite(speed) || speed === this.#speed) return;
    this.#speed = speed;
    c.speedChanged = true;
  }

  /**
   * @param {WindowName} name
   * @param {Window} w
   * @param {Change} c
   */
  #setView(name, w, c) {
    if (!Number.isFinite(w.min) || !Number.isFinite(w.max) || !(w.max > w.min)) return;
    const old = this.#views[name];
    if (old.min === w.min && old.max === w.max) return;
    this.#views = { ...this.#views, [name]: { min: w.min, max: w.max } };
    if (!c.viewChanged.includes(name)) c.viewChanged.push(name);
  }

  /** @returns {import("./doc.js").Cursor} */
  #cursor() {
    return { frame: this.#frame, arm: this.#arm, frames: this.frames };
  }

  /**
   * Applies an edit of the document with its undo step.
   * @param {Change} c
   * @param {(doc: Doc) => boolean} edit  changes the document, returns whether it did
   * @param {UndoStep} [undo]  when the edit takes an undo step
   * @param {boolean} [marks]  the edit is of the marks (segments, events), not only the form
   */
  #edit(c, edit, undo = "ifChanged", marks = true) {
    if (this.#readOnly) return;
    const before = JSON.stringify(this.#doc);
    const changed = edit(this.#doc);
    if (undo === "always" || (undo === "ifChanged" && changed)) this.#pushUndo(before);
    if (!changed) return;
    c.docChanged = true;
    if (marks) c.marksChanged = true;
  }

  /**
   * Records the document as it was before a change; a new change forgets the redo steps.
   * @param {string} before  the document, serialized
   */
  #pushUndo(before) {
    this.#undo.push(before);
    if (this.#undo.length > UNDO_DEPTH) this.#undo.shift();
    this.#redo = [];
    this.#typedAt = -Infinity;
  }

  /**
   * @param {string[]} from  the stack to take the document from
   * @param {string[]} to  the stack the current document goes to
   * @param {Change} c
   */
  #travel(from, to, c) {
    if (this.#readOnly) return;
    const doc = from.pop();
    if (doc === undefined) return;
    to.push(JSON.stringify(this.#doc));
    this.#doc = JSON.parse(doc);
    this.#typedAt = -Infinity;
    c.docChanged = true;
    c.marksChanged = true;
  }

  /**
   * Typing into the instruction: one undo step per burst of typing, a new one after a pause of
   * `TYPING_PAUSE_MS` or after any other change.
   * @param {string} text
   * @param {number} at
   * @param {Change} c
   */
  #typeInstruction(text, at, c) {
    if (this.#readOnly) return;
    if (text === this.#doc.form.instruction) return;
    if (!(at - this.#typedAt <= TYPING_PAUSE_MS)) this.#pushUndo(JSON.stringify(this.#doc));
    this.#typedAt = at;
    this.#doc.form = { ...this.#doc.form, instruction: text };
    c.docChanged = true;
  }

  /**
   * Loads a saved draft (or a submitted record): the document and, when it has one, the
   * playhead. The history starts here: nothing to undo.
   * @param {any} d
   * @param {Change} c
   */
  #load(d, c) {
    if (!d || typeof d !== "object") return;
    this.#doc = edits.readDoc(d);
    this.#undo = [];
    this.#redo = [];
    this.#typedAt = -Infinity;
    c.docChanged = true;
    c.marksChanged = true;
    if (Number.isInteger(d.frame) && this.clamp(d.frame) !== this.#frame) {
      this.#frame = this.clamp(d.frame);
      c.frameChanged = "load";
    }
  }
}
