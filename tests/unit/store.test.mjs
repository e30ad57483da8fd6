// Unit tests (node --test, no browser) for the annotate page's store: every command, what each
// one reports as changed, and the undo history. The document edits are checked against the
// frames an annotator would expect, written out by hand.
import { test } from "node:test";
import assert from "node:assert/strict";
import { Store } from "../../static/js/annotate/store.js";
import { follow, SPEEDS, TYPING_PAUSE_MS } from "../../static/js/annotate/commands.js";

const PROTOCOL = { phases: ["reach", "grasp", "transport", "place"], events: ["first_contact", "release"], bimanual: false };

/** A store over 90 frames, with every change it reports collected. */
function setup(protocol = PROTOCOL, frames = 90) {
  const store = new Store(frames, protocol);
  /** @type {any[]} */
  const changes = [];
  store.subscribe((c) => changes.push(c));
  return { store, changes };
}

/** The segments as [phase, start, end] (or with the arm), in document order. */
const segs = (/** @type {Store} */ s, arm = false) =>
  s.doc.segments.map((x) => (arm ? [x.phase, x.start_frame, x.end_frame, x.arm] : [x.phase, x.start_frame, x.end_frame]));

/** Seeks to `k` and starts `phase` there. */
function phaseAt(/** @type {Store} */ s, /** @type {number} */ k, /** @type {string} */ phase) {
  s.dispatch({ type: "seek", frame: k });
  return s.dispatch({ type: "startPhase", phase });
}

test("startPhase opens a segment to the end, splits the one under the playhead, renames at its start", () => {
  const { store } = setup();
  phaseAt(store, 0, "reach");
  assert.deepEqual(segs(store), [["reach", 0, 90]]);
  phaseAt(store, 20, "grasp");
  assert.deepEqual(segs(store), [["reach", 0, 20], ["grasp", 20, 90]]);
  phaseAt(store, 40, "transport");
  assert.deepEqual(segs(store), [["reach", 0, 20], ["grasp", 20, 40], ["transport", 40, 90]]);
  phaseAt(store, 20, "place");
  assert.deepEqual(segs(store), [["reach", 0, 20], ["place", 20, 40], ["transport", 40, 90]]);
});

test("startPhase in a gap runs up to the next segment, and the segments stay sorted", () => {
  const { store } = setup();
  phaseAt(store, 50, "place");
  phaseAt(store, 10, "reach");
  assert.deepEqual(segs(store), [["reach", 10, 50], ["place", 50, 90]]);
});

test("split cuts the segment under the playhead in two, both keeping the phase; not at its first frame", () => {
  const { store } = setup();
  phaseAt(store, 0, "reach");
  store.dispatch({ type: "seek", frame: 30 });
  assert.equal(store.dispatch({ type: "split" }).marksChanged, true);
  assert.deepEqual(segs(store), [["reach", 0, 30], ["reach", 30, 90]]);
  assert.equal(store.dispatch({ type: "split" }).marksChanged, false, "at a segment's first frame there is nothing to split");
});

test("trim moves a start or an end to the playhead, never past a neighbour", () => {
  const { store } = setup();
  phaseAt(store, 0, "reach");
  phaseAt(store, 20, "grasp");
  phaseAt(store, 40, "transport");
  // The end of "grasp" at 30: this frame becomes its last one.
  store.dispatch({ type: "seek", frame: 30 });
  store.dispatch({ type: "trim", edge: "end" });
  assert.deepEqual(segs(store), [["reach", 0, 20], ["grasp", 20, 31], ["transport", 40, 90]]);
  // The start of "transport" forward to 45 (from inside it; 35 is in the gap, nothing to trim).
  store.dispatch({ type: "seek", frame: 35 });
  assert.equal(store.segmentAt(35), undefined);
  assert.equal(store.dispatch({ type: "trim", edge: "start" }).docChanged, false);
  store.dispatch({ type: "seek", frame: 45 });
  store.dispatch({ type: "trim", edge: "start" });
  assert.deepEqual(segs(store), [["reach", 0, 20], ["grasp", 20, 31], ["transport", 45, 90]]);
  // In the gap, "end" extends the segment before the playhead up to it (inclusive).
  store.dispatch({ type: "seek", frame: 38 });
  store.dispatch({ type: "trim", edge: "end" });
  assert.deepEqual(segs(store), [["reach", 0, 20], ["grasp", 20, 39], ["transport", 45, 90]]);
  // The end of "grasp" can reach the start of "transport" and no further.
  store.dispatch({ type: "seek", frame: 44 });
  store.dispatch({ type: "trim", edge: "end" });
  assert.deepEqual(segs(store), [["reach", 0, 20], ["grasp", 20, 45], ["transport", 45, 90]]);
  // "start" in a gap, or a trim that moves nothing, changes nothing and takes no undo step.
  const before = store.canUndo;
  store.dispatch({ type: "seek", frame: 44 });
  assert.equal(store.dispatch({ type: "trim", edge: "end" }).docChanged, false);
  assert.equal(store.canUndo, before);
});

test("moveBoundary snaps to frames, moves a shared boundary for both segments, stays inside the episode", () => {
  const { store } = setup();
  phaseAt(store, 0, "reach");
  phaseAt(store, 20, "grasp");
  phaseAt(store, 40, "transport");
  const [, grasp, transport] = store.doc.segments;
  // reach ends where grasp starts: the cut between them moves for both, no gap opens.
  store.dispatch({ type: "moveBoundary", segment: grasp, edge: "start", frame: 12.6, record: true });
  assert.deepEqual(segs(store), [["reach", 0, 13], ["grasp", 13, 40], ["transport", 40, 90]]);
  store.dispatch({ type: "moveBoundary", segment: grasp, edge: "start", frame: 70, record: true });
  assert.deepEqual(segs(store).slice(0, 2), [["reach", 0, 39], ["grasp", 39, 40]], "a segment keeps at least one frame");
  store.dispatch({ type: "moveBoundary", segment: grasp, edge: "end", frame: 55, record: true });
  assert.deepEqual(segs(store).slice(1), [["grasp", 39, 55], ["transport", 55, 90]], "the end drags transport's start");
  store.dispatch({ type: "moveBoundary", segment: grasp, edge: "start", frame: -5, record: true });
  assert.deepEqual(segs(store)[0], ["reach", 0, 1], "reach keeps one frame");
  store.dispatch({ type: "moveBoundary", segment: transport, edge: "end", frame: 500, record: true });
  assert.deepEqual(segs(store)[2], ["transport", 55, 90], "the episode ends at 90");
  // Where segments do not touch, an edge moves alone, between its neighbours.
  store.dispatch({ type: "moveBoundary", segment: transport, edge: "end", frame: 70, record: true });
  store.dispatch({ type: "moveBoundary", segment: transport, edge: "end", frame: 120, record: true });
  assert.deepEqual(segs(store)[2], ["transport", 55, 90]);
});

test("a drag is one undo step: its first move records, the later ones join it", () => {
  const { store } = setup();
  phaseAt(store, 0, "reach");
  phaseAt(store, 20, "grasp");
  const reach = store.doc.segments[0];
  for (const [k, first] of [[15, true], [12, false], [10, false]]) {
    store.dispatch({ type: "moveBoundary", segment: reach, edge: "end", frame: /** @type {number} */ (k), record: /** @type {boolean} */ (first) });
  }
  assert.deepEqual(segs(store), [["reach", 0, 10], ["grasp", 10, 90]], "the shared boundary moved for both");
  store.dispatch({ type: "undo" });
  assert.deepEqual(segs(store), [["reach", 0, 20], ["grasp", 20, 90]], "one undo reverts the whole drag");
  store.dispatch({ type: "undo" });
  assert.deepEqual(segs(store), [["reach", 0, 90]]);
});

test("undo and redo walk the history; a new change forgets the redo steps", () => {
  const { store, changes } = setup();
  phaseAt(store, 0, "reach");
  phaseAt(store, 30, "grasp");
  store.dispatch({ type: "seek", frame: 27 });
  store.dispatch({ type: "markEvent", event: "first_contact" });
  assert.equal(store.doc.events.length, 1);
  changes.length = 0;
  const c = store.dispatch({ type: "undo" });
  assert.equal(c.marksChanged && c.docChanged, true);
  assert.equal(changes.length, 1);
  assert.equal(store.doc.events.length, 0);
  store.dispatch({ type: "undo" });
  assert.deepEqual(segs(store), [["reach", 0, 90]]);
  store.dispatch({ type: "redo" });
  assert.deepEqual(segs(store), [["reach", 0, 30], ["grasp", 30, 90]]);
  assert.equal(store.canRedo, true);
  store.dispatch({ type: "setForm", patch: { success: true } });
  assert.equal(store.canRedo, false, "a new change clears redo");
  assert.equal(store.dispatch({ type: "redo" }).docChanged, false);
  // Undo to the very start, then one more: nothing happens and no one is told.
  while (store.canUndo) store.dispatch({ type: "undo" });
  changes.length = 0;
  assert.equal(store.dispatch({ type: "undo" }).docChanged, false);
  assert.equal(changes.length, 0);
  assert.deepEqual(segs(store), []);
});

test("typing the instruction is one undo step per burst; a pause or another change starts a new one", () => {
  const { store } = setup();
  let t = 1000;
  for (const text of ["p", "pi", "pic", "pick"]) store.dispatch({ type: "typeInstruction", text, at: (t += 150) });
  t += TYPING_PAUSE_MS + 1;
  for (const text of ["pick ", "pick u", "pick up"]) store.dispatch({ type: "typeInstruction", text, at: (t += 150) });
  store.dispatch({ type: "setForm", patch: { score: 90 } });
  store.dispatch({ type: "typeInstruction", text: "pick up the", at: (t += 150) });
  assert.equal(store.doc.form.instruction, "pick up the");
  store.dispatch({ type: "undo" });
  assert.equal(store.doc.form.instruction, "pick up", "typing right after another change is its own step");
  assert.equal(store.doc.form.score, 90);
  store.dispatch({ type: "undo" });
  assert.equal(store.doc.form.score, null, "back to unset: a new form has no partial credit");
  store.dispatch({ type: "undo" });
  assert.equal(store.doc.form.instruction, "pick", "the second burst, after a pause, was one step");
  store.dispatch({ type: "undo" });
  assert.equal(store.doc.form.instruction, "", "the first burst was one step");
  assert.equal(store.canUndo, false);
  // Typing after an undo does not join the undone step (and forgets redo).
  store.dispatch({ type: "redo" });
  store.dispatch({ type: "typeInstruction", text: "pick it", at: (t += 10) });
  assert.equal(store.canRedo, false);
  store.dispatch({ type: "undo" });
  assert.equal(store.doc.form.instruction, "pick");
});

test("form changes: a success clears the failure cause; a change to the same value is no change", () => {
  const { store, changes } = setup();
  store.dispatch({ type: "setForm", patch: { success: false, failure_cause: "grasp" } });
  assert.equal(store.record().failure_cause, "grasp");
  const c = store.dispatch({ type: "setForm", patch: { success: true } });
  assert.equal(c.docChanged, true);
  assert.equal(c.marksChanged, false, "the marks did not change");
  assert.equal(store.doc.form.failure_cause, null);
  changes.length = 0;
  assert.equal(store.dispatch({ type: "setForm", patch: { success: true } }).docChanged, false);
  assert.equal(store.dispatch({ type: "setForm", patch: { metadata: {} } }).docChanged, false);
  assert.equal(changes.length, 0);
});

test("events: one per type and arm (marking again moves it), moved by drag within the episode, deleted", () => {
  const { store } = setup();
  store.dispatch({ type: "seek", frame: 40 });
  store.dispatch({ type: "markEvent", event: "release" });
  store.dispatch({ type: "seek", frame: 27 });
  store.dispatch({ type: "markEvent", event: "first_contact" });
  store.dispatch({ type: "seek", frame: 60 });
  store.dispatch({ type: "markEvent", event: "release" });
  assert.deepEqual(store.doc.events.map((e) => [e.type, e.frame]), [["first_contact", 27], ["release", 60]]);
  store.dispatch({ type: "moveEvent", event: store.doc.events[0], frame: -5.2, record: true });
  assert.deepEqual(store.doc.events.map((e) => [e.type, e.frame]), [["first_contact", 0], ["release", 60]]);
  store.dispatch({ type: "deleteEvent", event: store.doc.events[1] });
  assert.deepEqual(store.doc.events.map((e) => e.type), ["first_contact"]);
});

test("seek and step clamp to the episode and say how the playhead moved; the same frame is no change", () => {
  const { store, changes } = setup();
  assert.equal(store.dispatch({ type: "step", by: 10 }).frameChanged, "step");
  assert.equal(store.dispatch({ type: "seek", frame: 1e9 }).frameChanged, "seek");
  assert.equal(store.frame, 89);
  assert.equal(store.dispatch({ type: "step", by: 1 }).frameChanged, null);
  store.dispatch({ type: "seek", frame: 44.6 });
  assert.equal(store.frame, 45);
  store.dispatch({ type: "step", by: -100 });
  assert.equal(store.frame, 0);
  assert.deepEqual(changes.map((c) => c.frameChanged), ["step", "seek", "seek", "step"]);
});

test("the timeline window follows a step or a seek, not playback", () => {
  const { store } = setup();
  store.dispatch({ type: "setView", window: "timeline", min: 0, max: 20 });
  const c = store.dispatch({ type: "seek", frame: 50 });
  assert.deepEqual(c.viewChanged, ["timeline"]);
  assert.deepEqual(store.views.timeline, { min: 46, max: 66 }, "the playhead a fifth into the same span");
  assert.deepEqual(store.views.plots, { min: 0, max: 89 }, "the plots keep their own window");
  assert.deepEqual(store.dispatch({ type: "step", by: 1 }).viewChanged, [], "inside the window: no move");
  store.dispatch({ type: "seek", frame: 65 });
  store.dispatch({ type: "play" });
  for (let i = 0; i < 10; i++) assert.deepEqual(store.dispatch({ type: "advance" }).viewChanged, []);
  assert.equal(store.frame, 75);
});

test("follow keeps the window's span and stays inside the episode", () => {
  assert.deepEqual(follow({ min: 0, max: 20 }, 10, 90), { min: 0, max: 20 });
  assert.deepEqual(follow({ min: 0, max: 20 }, 88, 90), { min: 70, max: 90 });
  assert.deepEqual(follow({ min: 40, max: 60 }, 2, 90), { min: 0, max: 20 });
  assert.deepEqual(follow({ min: 0, max: 20 }, 19.4, 90), { min: 0, max: 20 });
  const past = follow({ min: 0, max: 20 }, 19.6, 90); // the last half frame of the window counts as outside
  assert.ok(Math.abs(past.min - 15.6) < 1e-9 && Math.abs(past.max - past.min - 20) < 1e-9, JSON.stringify(past));
});

test("play, advance, pause: play at the end starts over; advancing past the end pauses", () => {
  const { store } = setup();
  store.dispatch({ type: "seek", frame: 89 });
  const c = store.dispatch({ type: "play" });
  assert.equal(c.playingChanged, true);
  assert.equal(c.frameChanged, "seek");
  assert.equal(store.frame, 0);
  assert.equal(store.dispatch({ type: "play" }).playingChanged, false, "already playing");
  assert.equal(store.dispatch({ type: "advance" }).frameChanged, "play");
  store.dispatch({ type: "seek", frame: 88 });
  store.dispatch({ type: "advance" });
  const end = store.dispatch({ type: "advance" });
  assert.equal(end.playingChanged, true);
  assert.equal(store.playing, false);
  assert.equal(store.frame, 89);
  store.dispatch({ type: "togglePlay" });
  assert.equal(store.playing, true);
  store.dispatch({ type: "pause" });
  assert.equal(store.playing, false);
});

test("speed: set from the list, stepped within it, never beyond its ends", () => {
  const { store } = setup();
  assert.equal(store.speed, 1);
  store.dispatch({ type: "changeSpeed", by: 1 });
  store.dispatch({ type: "changeSpeed", by: 1 });
  assert.equal(store.speed, 2);
  assert.equal(store.dispatch({ type: "changeSpeed", by: 1 }).speedChanged, false);
  store.dispatch({ type: "setSpeed", speed: 0.25 });
  assert.equal(store.dispatch({ type: "changeSpeed", by: -1 }).speedChanged, false);
  assert.equal(store.dispatch({ type: "setSpeed", speed: 0 }).speedChanged, false, "not a speed");
  assert.deepEqual(SPEEDS, [0.25, 0.5, 1, 1.5, 2]);
});

test("switchArm alternates the lanes of a bimanual protocol; marks go to the active lane", () => {
  const { store } = setup({ ...PROTOCOL, bimanual: true });
  assert.equal(store.arm, "left");
  phaseAt(store, 0, "reach");
  assert.equal(store.dispatch({ type: "switchArm" }).armChanged, true);
  phaseAt(store, 10, "grasp");
  assert.deepEqual(segs(store, true), [["reach", 0, 90, "left"], ["grasp", 10, 90, "right"]]);
  assert.equal(setup().store.dispatch({ type: "switchArm" }).armChanged, false, "single-arm: one lane");
});

test("setView names its window and refuses an empty or non-finite one", () => {
  const { store, changes } = setup();
  assert.deepEqual(store.dispatch({ type: "setView", window: "plots", min: 10, max: 30 }).viewChanged, ["plots"]);
  assert.deepEqual(store.views.plots, { min: 10, max: 30 });
  assert.deepEqual(store.views.timeline, { min: 0, max: 90 });
  changes.length = 0;
  assert.deepEqual(store.dispatch({ type: "setView", window: "plots", min: 10, max: 30 }).viewChanged, []);
  assert.deepEqual(store.dispatch({ type: "setView", window: "plots", min: 30, max: 30 }).viewChanged, []);
  assert.deepEqual(store.dispatch({ type: "setView", window: "timeline", min: NaN, max: 30 }).viewChanged, []);
  assert.equal(changes.length, 0);
});

test("load restores a draft and its playhead; the history starts there", () => {
  const { store, changes } = setup();
  phaseAt(store, 0, "reach");
  const c = store.dispatch({
    type: "load",
    draft: { segments: [{ phase: "grasp", start_frame: 5, end_frame: 9, arm: null }], events: [], form: { score: 70 }, frame: 65 },
  });
  assert.equal(c.frameChanged, "load");
  assert.equal(c.marksChanged, true);
  assert.equal(store.frame, 65);
  assert.deepEqual(segs(store), [["grasp", 5, 9]]);
  assert.equal(store.doc.form.score, 70);
  assert.equal(store.doc.form.confidence, null, "missing form fields stay unset");
  assert.equal(store.canUndo, false);
  assert.deepEqual(store.draft().frame, 65);
  const n = changes.length;
  assert.equal(store.dispatch({ type: "load", draft: null }).docChanged, false);
  assert.equal(changes.length, n);
});

test("unsubscribe stops the notifications", () => {
  const store = new Store(10, PROTOCOL);
  let calls = 0;
  const off = store.subscribe(() => calls++);
  store.dispatch({ type: "step", by: 1 });
  off();
  store.dispatch({ type: "step", by: 1 });
  assert.equal(calls, 1);
});

test("a locked (accepted) document changes no more, while the playhead still moves", () => {
  const { store } = setup();
  phaseAt(store, 0, "reach");
  phaseAt(store, 30, "grasp");
  store.dispatch({ type: "markEvent", event: "first_contact" });
  const before = JSON.stringify(store.record());
  store.lock();
  phaseAt(store, 60, "place");
  store.dispatch({ type: "split" });
  store.dispatch({ type: "deleteSegment" });
  store.dispatch({ type: "markEvent", event: "release" });
  store.dispatch({ type: "setForm", patch: { score: 5 } });
  store.dispatch({ type: "typeInstruction", text: "x", at: 0 });
  store.dispatch({ type: "undo" });
  assert.equal(JSON.stringify(store.record()), before);
  assert.equal(store.frame, 60, "seeking still works");
  assert.equal(store.readOnly, true);
});

test("a new document has no judgement: outcome, partial credit, confidence and difficulty start unset", async () => {
  const { unsetFields, outcomeCheck, emptyForm } = await import("../../static/js/annotate/doc.js");
  const f = emptyForm();
  assert.deepEqual(unsetFields(f), ["outcome (success or failure)", "partial credit", "confidence", "difficulty"]);
  const set = { ...f, success: true, score: 90, confidence: 0.7, difficulty: 0.2 };
  assert.deepEqual(unsetFields(set), []);
  assert.equal(outcomeCheck(set), null);
  assert.match(outcomeCheck({ ...set, score: 40 }) ?? "", /Success with partial credit 40/);
  assert.equal(outcomeCheck({ ...set, score: 41 }), null);
  assert.match(outcomeCheck({ ...set, success: false, score: 70 }) ?? "", /Failure with partial credit 70/);
  assert.equal(outcomeCheck({ ...set, success: false, score: 69 }), null);
});
