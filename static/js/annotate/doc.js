// @ts-check
/**
 * The annotation document (segments, events, the episode form) and its edits, as plain
 * functions: each edit changes the document in place and returns whether it changed anything.
 * Only the store calls them (it takes the undo snapshots and tells the page); the unit tests
 * call them directly. Frames are reference-camera frame numbers: `start_frame` inclusive,
 * `end_frame` exclusive; segments of one lane (arm) never overlap.
 */

/**
 * @typedef {{phase: string, start_frame: number, end_frame: number, arm: string | null}} Segment
 * @typedef {{type: string, frame: number, arm: string | null}} MarkEvent
 * @typedef {{success: boolean | null, score: number | null, failure_cause: string | null, borderline: boolean,
 *   confidence: number | null, difficulty: number | null, instruction: string, metadata: Record<string, unknown>}} Form
 *   a judgement the annotator has not made yet is null: a value nobody set is not a label
 * @typedef {{segments: Segment[], events: MarkEvent[], form: Form}} Doc
 * @typedef {{frame: number, arm: string | null, frames: number}} Cursor
 *   where an edit applies: the playhead, the active lane and the episode's frame count
 */

/** @returns {Form} */
export function emptyForm() {
  return {
    success: null, score: null, failure_cause: null, borderline: false,
    confidence: null, difficulty: null, instruction: "", metadata: {},
  };
}

/** @returns {Doc} */
export function emptyDoc() {
  return { segments: [], events: [], form: emptyForm() };
}

/**
 * A document from a saved draft or a stored record; missing parts are empty.
 * @param {any} d
 * @returns {Doc}
 */
export function readDoc(d) {
  return {
    segments: Array.isArray(d.segments) ? d.segments : [],
    events: Array.isArray(d.events) ? d.events : [],
    form: { ...emptyForm(), ...(d.form ?? {}) },
  };
}

/**
 * Segments of lane `arm`, sorted by start.
 * @param {Doc} doc
 * @param {string | null} arm
 */
export function lane(doc, arm) {
  return doc.segments.filter((s) => s.arm === arm).sort((a, b) => a.start_frame - b.start_frame);
}

/**
 * The segment of lane `arm` holding frame `k`.
 * @param {Doc} doc
 * @param {string | null} arm
 * @param {number} k
 */
export function segmentAt(doc, arm, k) {
  return lane(doc, arm).find((s) => s.start_frame <= k && k < s.end_frame);
}

/** @param {Doc} doc */
function sortSegments(doc) {
  doc.segments.sort((a, b) => (a.arm ?? "").localeCompare(b.arm ?? "") || a.start_frame - b.start_frame);
}

/**
 * Starts phase `phase` at the playhead: splits the segment under the playhead (the right part
 * takes the phase; at its first frame it is renamed), or opens a new segment up to the next
 * one (or the end).
 * @param {Doc} doc
 * @param {Cursor} at
 * @param {string} phase
 */
export function startPhase(doc, at, phase) {
  const k = at.frame;
  const here = segmentAt(doc, at.arm, k);
  if (here && here.start_frame === k) {
    if (here.phase === phase) return false;
    here.phase = phase;
  } else if (here) {
    doc.segments.push({ phase, start_frame: k, end_frame: here.end_frame, arm: at.arm });
    here.end_frame = k;
  } else {
    const next = lane(doc, at.arm).find((s) => s.start_frame > k);
    doc.segments.push({ phase, start_frame: k, end_frame: next ? next.start_frame : at.frames, arm: at.arm });
  }
  sortSegments(doc);
  return true;
}

/**
 * Splits the segment under the playhead in two at the playhead (both keep the phase).
 * @param {Doc} doc
 * @param {Cursor} at
 */
export function split(doc, at) {
  const here = segmentAt(doc, at.arm, at.frame);
  if (!here || here.start_frame === at.frame) return false;
  doc.segments.push({ phase: here.phase, start_frame: at.frame, end_frame: here.end_frame, arm: at.arm });
  here.end_frame = at.frame;
  sortSegments(doc);
  return true;
}

/**
 * @param {Doc} doc
 * @param {Readonly<Segment> | undefined} seg
 */
export function removeSegment(doc, seg) {
  const before = doc.segments.length;
  doc.segments = doc.segments.filter((s) => s !== seg);
  return doc.segments.length !== before;
}

/**
 * The one rule for a boundary: a start stays at or after the previous segment's end (or 0)
 * and before its own end; an end stays after its own start and at or before the next
 * segment's start (or the episode's end). Returns whether the boundary moved.
 * @param {Doc} doc
 * @param {number} frames
 * @param {Segment} seg
 * @param {"start" | "end"} edge
 * @param {number} k  the wanted boundary frame
 */
function setEdge(doc, frames, seg, edge, k) {
  const ln = lane(doc, seg.arm);
  const i = ln.indexOf(seg);
  if (edge === "start") {
    const v = Math.max(i > 0 ? ln[i - 1].end_frame : 0, Math.min(k, seg.end_frame - 1));
    if (v === seg.start_frame) return false;
    seg.start_frame = v;
  } else {
    const v = Math.min(i + 1 < ln.length ? ln[i + 1].start_frame : frames, Math.max(k, seg.start_frame + 1));
    if (v === seg.end_frame) return false;
    seg.end_frame = v;
  }
  return true;
}

/**
 * Sets the start ("start") or the end ("end", exclusive: the playhead frame becomes the last
 * one inside) of the segment under the playhead, within its neighbours. For "end" past the
 * last segment's end, that segment is extended or cut back.
 * @param {Doc} doc
 * @param {Cursor} at
 * @param {"start" | "end"} edge
 */
export function trim(doc, at, edge) {
  const k = at.frame;
  const here = segmentAt(doc, at.arm, k)
    ?? (edge === "end" ? lane(doc, at.arm).filter((s) => s.end_frame <= k).pop() : undefined);
  if (!here) return false;
  return setEdge(doc, at.frames, here, edge, edge === "start" ? k : k + 1);
}

/**
 * Moves a boundary of `seg` (a drag) to frame `k`, snapped to frames, within its neighbours.
 * @param {Doc} doc
 * @param {number} frames
 * @param {Readonly<Segment>} seg
 * @param {"start" | "end"} edge
 * @param {number} k
 */
export function moveBoundary(doc, frames, seg, edge, k) {
  const mine = doc.segments.find((s) => s === seg);
  if (!mine) return false;
  // A boundary two segments share (one ends where the next starts) moves for both, as one
  // cut between them; a drag must not open a gap. Each keeps at least one frame.
  const ln = lane(doc, mine.arm);
  const i = ln.indexOf(mine);
  const [left, right] = edge === "end" ? [mine, ln[i + 1]] : [ln[i - 1], mine];
  if (left && right && left.end_frame === right.start_frame) {
    const v = Math.max(left.start_frame + 1, Math.min(Math.round(k), right.end_frame - 1));
    if (v === left.end_frame) return false;
    left.end_frame = v;
    right.start_frame = v;
    return true;
  }
  return setEdge(doc, frames, mine, edge, Math.round(k));
}

/**
 * Marks event `type` at the playhead: one per type and arm, so an existing one moves here.
 * @param {Doc} doc
 * @param {Cursor} at
 * @param {string} type
 */
export function markEvent(doc, at, type) {
  const existing = doc.events.find((e) => e.type === type && e.arm === at.arm);
  if (existing && existing.frame === at.frame) return false;
  if (existing) existing.frame = at.frame;
  else doc.events.push({ type, frame: at.frame, arm: at.arm });
  doc.events.sort((a, b) => a.frame - b.frame);
  return true;
}

/**
 * Moves event `ev` to frame `k` (already clamped to the episode).
 * @param {Doc} doc
 * @param {Readonly<MarkEvent>} ev
 * @param {number} k
 */
export function moveEvent(doc, ev, k) {
  const mine = doc.events.find((e) => e === ev);
  if (!mine || mine.frame === k) return false;
  mine.frame = k;
  doc.events.sort((a, b) => a.frame - b.frame);
  return true;
}

/**
 * @param {Doc} doc
 * @param {Readonly<MarkEvent>} ev
 */
export function deleteEvent(doc, ev) {
  const before = doc.events.length;
  doc.events = doc.events.filter((e) => e !== ev);
  return doc.events.length !== before;
}

/**
 * Accepts detector suggestions: each event is marked at its frame in its lane (an existing one
 * of the type and arm moves there, as with the event keys), each phase starts at its frame in
 * its lane (as with the phase keys). Returns whether anything changed.
 * @param {Doc} doc
 * @param {number} frames
 * @param {ReadonlyArray<Readonly<MarkEvent>>} events
 * @param {ReadonlyArray<{phase: string, frame: number, arm: string | null}>} phases
 */
export function accept(doc, frames, events, phases) {
  let changed = false;
  for (const e of events) changed = markEvent(doc, { frame: e.frame, arm: e.arm, frames }, e.type) || changed;
  for (const p of phases) changed = startPhase(doc, { frame: p.frame, arm: p.arm, frames }, p.phase) || changed;
  return changed;
}

/**
 * Changes form fields; a success clears the failure cause.
 * @param {Doc} doc
 * @param {Partial<Form>} patch
 */
export function setForm(doc, patch) {
  const next = { ...doc.form, ...patch };
  if (next.success === true) next.failure_cause = null;
  const f = doc.form;
  const same = /** @type {(keyof Form)[]} */ (Object.keys(next)).every((key) =>
    key === "metadata" ? JSON.stringify(next.metadata) === JSON.stringify(f.metadata) : next[key] === f[key]);
  if (same) return false;
  doc.form = next;
  return true;
}

/**
 * What must still be set before a submit: the outcome, the partial credit, the confidence and
 * the difficulty, none of which has a default (a value nobody chose is not a judgement).
 * @param {Form} f
 * @returns {string[]}
 */
export function unsetFields(f) {
  /** @type {[unknown, string][]} */
  const fields = [[f.success, "outcome (success or failure)"], [f.score, "partial credit"],
    [f.confidence, "confidence"], [f.difficulty, "difficulty"]];
  return fields.filter(([v]) => v === null || v === undefined).map(([, name]) => name);
}

/**
 * An outcome and a partial credit that contradict each other and need a confirmation: success
 * with a score in the failure bands (40 or less), or a failure with 70 or more. Null when
 * they agree.
 * @param {Form} f
 * @returns {string | null}
 */
export function outcomeCheck(f) {
  if (f.score === null) return null;
  if (f.success === true && f.score <= 40) return `Success with partial credit ${f.score}, a failure band`;
  if (f.success === false && f.score >= 70) return `Failure with partial credit ${f.score}, near full credit`;
  return null;
}

/**
 * The record as the submit API takes it.
 * @param {Doc} doc
 */
export function toRecord(doc) {
  const f = doc.form;
  return {
    success: f.success, score: f.score, failure_cause: f.success ? null : f.failure_cause,
    borderline: f.borderline, confidence: f.confidence, difficulty: f.difficulty,
    instruction: f.instruction, segments: doc.segments, events: doc.events, metadata: f.metadata,
  };
}
