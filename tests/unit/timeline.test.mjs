// Unit tests (node --test, no browser) for the timeline's window arithmetic.
import { test } from "node:test";
import assert from "node:assert/strict";
import { zoomWindow, panWindow, thumbPlan, eventLabels } from "../../static/js/annotate/timeline.js";

const close = (/** @type {number} */ a, /** @type {number} */ b) => Math.abs(a - b) < 1e-9;

test("zoom keeps the frame under the pointer where it was, between 8 frames and the whole episode", () => {
  const view = { min: 0, max: 90 };
  const z = zoomWindow(view, 0.8, 45, 90);
  assert.ok(close(z.max - z.min, 72));
  assert.ok(close((45 - z.min) / (z.max - z.min), (45 - view.min) / (view.max - view.min)), "same fraction");
  let w = view;
  for (let i = 0; i < 40; i++) w = zoomWindow(w, 0.8, 30, 90);
  assert.ok(close(w.max - w.min, 8), "no narrower than 8 frames");
  assert.ok(w.min <= 30 && 30 <= w.max);
  for (let i = 0; i < 40; i++) w = zoomWindow(w, 1.25, 80, 90);
  assert.deepEqual(w, { min: 0, max: 90 }, "no wider than the episode, and inside it");
});

test("pan keeps the span and stops at the episode's ends", () => {
  assert.deepEqual(panWindow({ min: 10, max: 30 }, 5, 90), { min: 15, max: 35 });
  assert.deepEqual(panWindow({ min: 10, max: 30 }, -50, 90), { min: 0, max: 20 });
  assert.deepEqual(panWindow({ min: 10, max: 30 }, 500, 90), { min: 70, max: 90 });
});

test("the filmstrip asks for every thumbnail its view shows, short episodes included", () => {
  // Frames the drawing loop shows: from the step-aligned start to the view's end.
  const shown = (/** @type {number} */ v0, /** @type {number} */ v1, /** @type {number} */ step) => {
    const out = [];
    for (let k = Math.floor(v0 / step) * step; k < v1; k += step) out.push(k);
    return out;
  };
  for (const [frames, width] of [[45, 1150], [29, 1000], [90, 1200], [600, 1400], [5000, 900], [3, 800]]) {
    for (const [v0, v1] of [[0, frames], [Math.floor(frames / 3), frames], [0, Math.max(2, Math.floor(frames / 2))]]) {
      const { first, step, count } = thumbPlan(v0, v1, frames, width);
      const fetched = new Set(Array.from({ length: count }, (_, i) => first + i * step));
      const missing = shown(v0, v1, step).filter((k) => k < frames && !fetched.has(k));
      assert.deepEqual(missing, [], `${frames} frames at ${width} px, view ${v0}–${v1}`);
      assert.ok(count <= 1024);
    }
  }
});

test("event labels never overlap: full, else short, else none", () => {
  const ev = (/** @type {string} */ type, /** @type {number} */ frame) => ({ type, frame, arm: null });
  const measure = (/** @type {string} */ t) => t.length * 6;
  const xOf = (/** @type {number} */ f) => f * 10;
  // Far apart: full labels. "first contact 0" is 15 characters, 90 px.
  assert.deepEqual(eventLabels([ev("first_contact", 0), ev("release", 40)], xOf, measure), ["first contact 0", "release 40"]);
  // Close: the first gets its short label, a third right after gets none.
  const close = eventLabels([ev("first_contact", 10), ev("stable_grasp", 16), ev("release", 17)], xOf, measure);
  assert.deepEqual(close, ["C 10", null, "release 17"], "the short label is the event's key");
  // Whatever the spacing, drawn labels never overlap one another or the next marker.
  for (let gap = 1; gap < 30; gap++) {
    const evs = [ev("first_contact", 5), ev("stable_grasp", 5 + gap), ev("release", 5 + 2 * gap)];
    const labels = eventLabels(evs, xOf, measure);
    let end = -Infinity;
    labels.forEach((l, i) => {
      if (!l) return;
      const x = xOf(evs[i].frame) + 8;
      assert.ok(x >= end, `gap ${gap}: label ${i} overlaps the one before`);
      end = x + measure(l);
      if (i + 1 < evs.length) assert.ok(end <= xOf(evs[i + 1].frame) - 6, `gap ${gap}: label ${i} runs into the next marker`);
    });
  }
});
