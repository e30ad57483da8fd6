// Unit tests (node --test, no browser) for the reconcile player's difference jumps, spans,
// lanes, ruler and window arithmetic (static/js/reconcile/diffs.js).
import { test } from "node:test";
import assert from "node:assert/strict";
import { nextDiff, prevDiff, diffSpan, laneList, rulerTicks, zoomAround, reveal, fitLabels } from "../../static/js/reconcile/diffs.js";

/**
 * @param {number} frame
 * @param {Partial<import("../../static/js/reconcile/diffs.js").Difference>} [more]
 * @returns {import("../../static/js/reconcile/diffs.js").Difference}
 */
const d = (frame, more = {}) => ({ kind: "event", field: "events", arm: null, frame, a: frame, b: null, what: "release", detail: "", ...more });

test("next and previous go from the playhead to the nearest difference after or before it", () => {
  const diffs = [d(10), d(25), d(40)];
  assert.equal(nextDiff(diffs, 0, null), 0);
  assert.equal(nextDiff(diffs, 10, null), 1, "a difference at the playhead is not 'next'");
  assert.equal(nextDiff(diffs, 30, null), 2);
  assert.equal(nextDiff(diffs, 40, null), null, "none after the last");
  assert.equal(prevDiff(diffs, 30, null), 1);
  assert.equal(prevDiff(diffs, 10, null), null, "none before the first");
  assert.equal(prevDiff(diffs, 99, null), 2);
  assert.equal(nextDiff([], 0, null), null);
  assert.equal(prevDiff([], 5, null), null);
});

test("differences sharing a frame each get their turn, in both directions", () => {
  const diffs = [d(10), d(20), d(20, { kind: "boundary", field: "segments" }), d(30)];
  assert.equal(nextDiff(diffs, 10, 0), 1);
  assert.equal(nextDiff(diffs, 20, 1), 2, "the second one at frame 20");
  assert.equal(nextDiff(diffs, 20, 2), 3);
  assert.equal(prevDiff(diffs, 20, 2), 1);
  assert.equal(prevDiff(diffs, 20, 1), 0);
  // Once the playhead has moved off the difference jumped to, the frame decides.
  assert.equal(nextDiff(diffs, 21, 1), 3);
  assert.equal(prevDiff(diffs, 19, 2), 0);
  assert.equal(nextDiff(diffs, 30, 3), null);
});

test("a difference spans both sides' marks; a phase difference its stretch", () => {
  assert.deepEqual(diffSpan(d(20, { kind: "boundary", a: 20, b: 28 })), [20, 29]);
  assert.deepEqual(diffSpan(d(20, { a: 28, b: 20 })), [20, 29]);
  assert.deepEqual(diffSpan(d(55, { a: null, b: 55 })), [55, 56], "a mark only one side has");
  assert.deepEqual(diffSpan(d(22, { kind: "phase", a: 22, b: 60 })), [22, 60]);
});

test("the lanes put A above B (then C, …), arm by arm when bimanual", () => {
  assert.deepEqual(laneList(false, ["ann", "bob"]).map((l) => [l.side, l.arm, l.label]),
    [[0, null, "A ann"], [1, null, "B bob"]]);
  assert.deepEqual(laneList(true, ["ann", "bob"]).map((l) => [l.side, l.arm]),
    [[0, "left"], [1, "left"], [0, "right"], [1, "right"]]);
  assert.deepEqual(laneList(false, ["final", "ann", "bob"]).map((l) => l.label), ["A final", "B ann", "C bob"]);
  assert.deepEqual(laneList(false, []), [], "no annotation: no lane");
});

test("the ruler labels round frame numbers at least 56 px apart, inside the window", () => {
  const r = rulerTicks(0, 60, 1200);
  assert.equal(r.step, 5, "20 px a frame: every 5th");
  assert.deepEqual(r.ticks.slice(0, 3), [0, 5, 10]);
  assert.equal(r.ticks.at(-1), 55);
  const z = rulerTicks(13.5, 21.5, 800);
  assert.equal(z.step, 1);
  assert.deepEqual(z.ticks, [14, 15, 16, 17, 18, 19, 20, 21]);
  assert.equal(rulerTicks(0, 5000, 600).step, 500);
});

test("zoom keeps the frame under the pointer, between 8 frames and the whole episode", () => {
  const z = zoomAround({ min: 0, max: 100 }, 0.5, 50, 100);
  assert.deepEqual(z, { min: 25, max: 75 });
  let w = { min: 0, max: 100 };
  for (let i = 0; i < 30; i++) w = zoomAround(w, 0.5, 90, 100);
  assert.equal(w.max - w.min, 8);
  for (let i = 0; i < 30; i++) w = zoomAround(w, 2, 90, 100);
  assert.deepEqual(w, { min: 0, max: 100 });
});

test("a jump keeps the window when it shows the difference, else centres it with context", () => {
  assert.deepEqual(reveal({ min: 0, max: 60 }, 20, 29, 60), { min: 0, max: 60 });
  const w = reveal({ min: 0, max: 20 }, 40, 49, 100);
  assert.ok(w.min <= 40 && w.max >= 49, JSON.stringify(w));
  assert.equal(w.max - w.min, 27, "three times the span when that is wider than the window");
  assert.deepEqual(reveal({ min: 0, max: 20 }, 95, 100, 100), { min: 80, max: 100 }, "inside the episode");
});

test("event labels never overlap: the full one, else the frame, else none", () => {
  const measure = (/** @type {string} */ t) => t.length * 6;
  const marks = [
    { x: 100, full: "first contact 14", short: "14" },
    { x: 140, full: "stable grasp 20", short: "20" },
    { x: 150, full: "release 22", short: "22" },
    { x: 400, full: "release 46", short: "46" },
  ];
  // 96 px of label does not fit before the marker at 140; "14" does. "20" would run into the
  // marker at 150; "release 22" fits (nothing follows until 400).
  assert.deepEqual(fitLabels(marks, measure), ["14", null, "release 22", "release 46"]);
  assert.deepEqual(fitLabels([{ x: 0, full: "release 5", short: "5" }], measure), ["release 5"]);
});
