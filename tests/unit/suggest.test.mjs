// Unit tests (node --test, no browser) for the detectors' suggestions on the annotate page:
// which are pending, which one "A" accepts, and what accepting does to the document (marks
// the annotator then owns, one undo step), with the frames written out by hand.
import { test } from "node:test";
import assert from "node:assert/strict";
import { Store } from "../../static/js/annotate/store.js";
import { suggestionList, pending, nearest, acceptCommand, describe } from "../../static/js/annotate/suggest.js";

const PROTOCOL = { phases: ["reach", "grasp", "transport", "place"], events: ["first_contact", "release"], bimanual: false };

/** What the API answers for a 90-frame pick: two events, four phases. */
const BODY = {
  events: [{ type: "first_contact", frame: 31, arm: null, confidence: 0.95 }, { type: "release", frame: 74, arm: null, confidence: 0.9 }],
  segments: [
    { phase: "reach", start_frame: 0, end_frame: 30, arm: null, confidence: 0.8 },
    { phase: "grasp", start_frame: 30, end_frame: 45, arm: null, confidence: 0.7 },
    { phase: "transport", start_frame: 45, end_frame: 68, arm: null, confidence: 0.75 },
    { phase: "place", start_frame: 68, end_frame: 90, arm: null, confidence: 0.6 },
  ],
  success: { success: true, confidence: 0.9, source: "cairn.success", reason: "released on the target" },
};

test("the list: events, then phase starts, with their confidence in words", () => {
  const list = suggestionList(BODY);
  assert.deepEqual(list.map((s) => [s.kind, s.frame]), [["event", 31], ["event", 74], ["phase", 0], ["phase", 30], ["phase", 45], ["phase", 68]]);
  assert.equal(describe(list[0]), "first contact @ 31 · 95%");
  assert.equal(describe(list[3]), "grasp starts @ 30 · 70%");
});

test("the nearest pending one in the lane; a tie goes to the event", () => {
  const list = suggestionList(BODY);
  const empty = { segments: [], events: [] };
  assert.deepEqual(nearest(list, empty, 33, null), list[0], "31 is nearer than 30");
  assert.deepEqual(nearest(list, empty, 70, null), list[5], "68 is nearer than 74");
  const tie = suggestionList({ ...BODY, events: [{ type: "first_contact", frame: 30, arm: null, confidence: 0.9 }] });
  assert.equal(nearest(tie, empty, 30, null)?.kind, "event");
  assert.equal(nearest(list, empty, 30, "left"), null, "another lane has none");
  const marked = { segments: [], events: [{ type: "first_contact", frame: 40, arm: null }] };
  assert.equal(pending(marked, list[0]), false, "the annotator's own first contact deals with it");
  assert.deepEqual(nearest(list, marked, 33, null), list[3], "so A takes the grasp start");
});

test("accepting marks the event and starts the phase at the suggested frames, one undo step", () => {
  const store = new Store(90, PROTOCOL);
  const list = suggestionList(BODY);
  store.dispatch({ type: "seek", frame: 10 });
  const c = store.dispatch(acceptCommand([list[1]]));
  assert.ok(c.docChanged && c.marksChanged);
  assert.deepEqual(store.doc.events, [{ type: "release", frame: 74, arm: null }]);
  assert.equal(store.frame, 10, "the playhead stays");
  // The annotator moves it: it is theirs; accepting all leaves it where they put it.
  store.dispatch({ type: "moveEvent", event: store.doc.events[0], frame: 76, record: true });
  store.dispatch(acceptCommand(list.filter((s) => pending(store.doc, s))));
  assert.deepEqual(store.doc.events.map((e) => [e.type, e.frame]), [["first_contact", 31], ["release", 76]]);
  assert.deepEqual(store.doc.segments.map((s) => [s.phase, s.start_frame, s.end_frame]),
    [["reach", 0, 30], ["grasp", 30, 45], ["transport", 45, 68], ["place", 68, 90]]);
  store.dispatch({ type: "undo" });
  assert.deepEqual(store.doc.segments, [], "accept-all was one step");
  assert.deepEqual(store.doc.events.map((e) => e.frame), [76]);
  store.dispatch({ type: "undo" });
  store.dispatch({ type: "undo" });
  assert.deepEqual(store.doc.events, [], "and the first accept another");
});

test("phase starts accepted in any order tile the lane the same way", () => {
  const store = new Store(90, PROTOCOL);
  const phases = suggestionList(BODY).filter((s) => s.kind === "phase");
  for (const s of [phases[2], phases[0], phases[3], phases[1]]) store.dispatch(acceptCommand([s]));
  assert.deepEqual(store.doc.segments.map((s) => [s.phase, s.start_frame, s.end_frame]),
    [["reach", 0, 30], ["grasp", 30, 45], ["transport", 45, 68], ["place", 68, 90]]);
});

test("labels only where they fit before the next suggestion's mark", async () => {
  const { fittingLabels } = await import("../../static/js/annotate/suggest.js");
  const list = suggestionList(BODY).filter((s) => s.kind === "phase");
  // 10 px per frame, 6 px per character: "grasp? 70%" (10 characters) needs 4 + 60 + 6 px.
  const labels = fittingLabels(list, (s) => s.frame * 10, (s) => `${s.kind === "phase" ? s.phase : ""}? x`, (t) => t.length * 6, 900);
  assert.deepEqual([...labels.values()], ["reach? x", "grasp? x", "transport? x", "place? x"]);
  const close = [{ ...list[1], frame: 30 }, { ...list[2], frame: 33 }];
  assert.deepEqual([...fittingLabels(close, (s) => s.frame * 10, () => "grasp? 70%", (t) => t.length * 6, 900).values()],
    ["grasp? 70%"], "the first would run into the second at 330 px: only the last keeps its label");
});
