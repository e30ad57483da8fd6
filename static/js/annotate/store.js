// @ts-check
/**
 * The annotate page's state and the one reducer every input goes through. The integer
 * reference-frame index is the canonical position; marks are frame numbers on that camera.
 * Marks and form fields have undo/redo; playback state does not.
 */

/**
 * @typedef {{phase: string, start_frame: number, end_frame: number, arm: string | null}} Segment
 * @typedef {{type: string, frame: number, arm: string | null}} MarkEvent
 * @typedef {{success: boolean | null, score: number, failure_cause: string | null, borderline: boolean,
 *   confidence: number, difficulty: number, instruction: string, metadata: Record<string, unknown>}} Form
 * @typedef {{segments: Segment[], events: MarkEvent[], form: Form}} Doc
 */

/** @returns {Form} */
export function emptyForm() {
  return {
    success: null, score: 50, failure_cause: null, borderline: false,
    confidence: 0.8, difficulty: 0.5, instruction: "", metadata: {},
  };
}

export class Store {
  /**
   * @param {number} frames  reference-camera frame count
   * @param {{phases: string[], events: string[], bimanual: boolean, vocabulary?: any, metadata_fields?: any[]}} protocol
   */
  constructor(frames, protocol) {
    this.frames = frames;
    this.protocol = protocol;
    this.frame = 0;
    this.playing = false;
    this.speed = 1;
    /** @type {string | null} */
    this.arm = protocol.bimanual ? "left" : null;
    /** @type {Doc} */
    this.doc = { segments: [], events: [], form: emptyForm() };
    /** @type {string[]} */
    this.undoStack = [];
    /** @type {string[]} */
    this.redoStack = [];
    /** @type {Set<(why: string) => void>} */
    this.listeners = new Set();
  }

  /** @param {(why: string) => void} fn */
  subscribe(fn) {
    this.listeners.add(fn);
  }

  /** @param {string} why */
  emit(why) {
    for (const fn of this.listeners) fn(why);
  }

  /** @param {number} k */
  clamp(k) {
    return Math.max(0, Math.min(this.frames - 1, Math.round(k)));
  }

  /**
   * Moves the playhead.
   * @param {number} k
   * @param {"step" | "seek" | "play"} how
   */
  seek(k, how = "seek") {
    const next = this.clamp(k);
    if (next === this.frame) return;
    this.frame = next;
    this.emit(how === "play" ? "play-frame" : how);
  }

  /** Records the document before a change, for undo. */
  snapshot() {
    this.undoStack.push(JSON.stringify(this.doc));
    if (this.undoStack.length > 500) this.undoStack.shift();
    this.redoStack = [];
  }

  undo() {
    const prev = this.undoStack.pop();
    if (prev === undefined) return;
    this.redoStack.push(JSON.stringify(this.doc));
    this.doc = JSON.parse(prev);
    this.emit("doc");
  }

  redo() {
    const next = this.redoStack.pop();
    if (next === undefined) return;
    this.undoStack.push(JSON.stringify(this.doc));
    this.doc = JSON.parse(next);
    this.emit("doc");
  }

  /** Segments of the active lane, sorted. */
  lane() {
    return this.doc.segments.filter((s) => s.arm === this.arm).sort((a, b) => a.start_frame - b.start_frame);
  }

  /** @param {number} k */
  segmentAt(k) {
    return this.lane().find((s) => s.start_frame <= k && k < s.end_frame);
  }

  sortSegments() {
    this.doc.segments.sort((a, b) => (a.arm ?? "").localeCompare(b.arm ?? "") || a.start_frame - b.start_frame);
  }

  /**
   * Starts phase `phase` at the playhead: splits the segment under the playhead (the right part
   * takes the phase), or opens a new segment up to the next one (or the end).
   * @param {string} phase
   */
  startPhase(phase) {
    const k = this.frame;
    this.snapshot();
    const here = this.segmentAt(k);
    if (here && here.start_frame === k) {
      here.phase = phase;
    } else if (here) {
      this.doc.segments.push({ phase, start_frame: k, end_frame: here.end_frame, arm: this.arm });
      here.end_frame = k;
    } else {
      const next = this.lane().find((s) => s.start_frame > k);
      this.doc.segments.push({ phase, start_frame: k, end_frame: next ? next.start_frame : this.frames, arm: this.arm });
    }
    this.sortSegments();
    this.emit("doc");
  }

  /** Splits the segment under the playhead in two at the playhead (both keep the phase). */
  split() {
    const k = this.frame;
    const here = this.segmentAt(k);
    if (!here || here.start_frame === k) return;
    this.snapshot();
    this.doc.segments.push({ phase: here.phase, start_frame: k, end_frame: here.end_frame, arm: this.arm });
    here.end_frame = k;
    this.sortSegments();
    this.emit("doc");
  }

  /** Deletes the segment under the playhead. */
  deleteSegment() {
    const here = this.segmentAt(this.frame);
    if (!here) return;
    this.snapshot();
    this.doc.segments = this.doc.segments.filter((s) => s !== here);
    this.emit("doc");
  }

  /**
   * Sets the start ("start") or the end ("end", exclusive: the playhead frame is the last one
   * inside) of the segment under the playhead, within its neighbours.
   * @param {"start" | "end"} which
   */
  trim(which) {
    const k = this.frame;
    const lane = this.lane();
    const here = this.segmentAt(k) ?? (which === "end" ? lane.filter((s) => s.end_frame <= k).pop() : undefined);
    if (!here) return;
    this.snapshot();
    const i = lane.indexOf(here);
    if (which === "start") {
      const min = i > 0 ? lane[i - 1].end_frame : 0;
      here.start_frame = Math.max(min, Math.min(k, here.end_frame - 1));
    } else {
      const max = i + 1 < lane.length ? lane[i + 1].start_frame : this.frames;
      here.end_frame = Math.min(max, Math.max(k + 1, here.start_frame + 1));
    }
    this.emit("doc");
  }

  /**
   * Moves a boundary of a segment (by drag), snapped to frames and kept within neighbours.
   * @param {Segment} seg
   * @param {"start" | "end"} edge
   * @param {number} k
   * @param {boolean} record  take an undo snapshot first (the first move of a drag)
   */
  moveBoundary(seg, edge, k, record) {
    const lane = this.doc.segments.filter((s) => s.arm === seg.arm).sort((a, b) => a.start_frame - b.start_frame);
    const i = lane.indexOf(seg);
    if (record) this.snapshot();
    if (edge === "start") {
      const min = i > 0 ? lane[i - 1].end_frame : 0;
      seg.start_frame = Math.max(min, Math.min(Math.round(k), seg.end_frame - 1));
    } else {
      const max = i + 1 < lane.length ? lane[i + 1].start_frame : this.frames;
      seg.end_frame = Math.min(max, Math.max(Math.round(k), seg.start_frame + 1));
    }
    this.emit("doc");
  }

  /**
   * Marks event `type` at the playhead (one per type and arm: an existing one moves here).
   * @param {string} type
   */
  markEvent(type) {
    this.snapshot();
    const existing = this.doc.events.find((e) => e.type === type && e.arm === this.arm);
    if (existing) existing.frame = this.frame;
    else this.doc.events.push({ type, frame: this.frame, arm: this.arm });
    this.doc.events.sort((a, b) => a.frame - b.frame);
    this.emit("doc");
  }

  /**
   * @param {MarkEvent} ev
   * @param {number} k
   * @param {boolean} record
   */
  moveEvent(ev, k, record) {
    if (record) this.snapshot();
    ev.frame = this.clamp(k);
    this.doc.events.sort((a, b) => a.frame - b.frame);
    this.emit("doc");
  }

  /** @param {MarkEvent} ev */
  deleteEvent(ev) {
    this.snapshot();
    this.doc.events = this.doc.events.filter((e) => e !== ev);
    this.emit("doc");
  }

  /** @param {Segment} seg */
  removeSegment(seg) {
    this.snapshot();
    this.doc.segments = this.doc.segments.filter((s) => s !== seg);
    this.emit("doc");
  }

  /**
   * Changes a form field.
   * @param {Partial<Form>} patch
   */
  setForm(patch) {
    this.snapshot();
    Object.assign(this.doc.form, patch);
    if (this.doc.form.success === true) this.doc.form.failure_cause = null;
    this.emit("form");
  }

  /** The record as the API takes it. */
  record() {
    const f = this.doc.form;
    return {
      success: f.success, score: f.score, failure_cause: f.success ? null : f.failure_cause,
      borderline: f.borderline, confidence: f.confidence, difficulty: f.difficulty,
      instruction: f.instruction, segments: this.doc.segments, events: this.doc.events, metadata: f.metadata,
    };
  }

  /**
   * Restores a draft saved by `draft()`.
   * @param {any} d
   */
  restore(d) {
    if (!d || typeof d !== "object") return;
    this.doc = {
      segments: Array.isArray(d.segments) ? d.segments : [],
      events: Array.isArray(d.events) ? d.events : [],
      form: { ...emptyForm(), ...(d.form ?? {}) },
    };
    if (Number.isInteger(d.frame)) this.frame = this.clamp(d.frame);
    this.emit("doc");
  }

  /** What autosave stores: the document and where the playhead was. */
  draft() {
    return { ...this.doc, frame: this.frame };
  }
}
