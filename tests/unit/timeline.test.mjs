// Unit tests (node --test, no browser) for the timeline's window arithmetic and the wheel.
import { test } from "node:test";
import assert from "node:assert/strict";
import { zoomWindow, panWindow, thumbPlan, eventLabels, wheelWindow } from "../../static/js/annotate/timeline.js";
import { wheelIntent, zoomFactor } from "../../static/js/annotate/wheel.js";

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

test("the wheel: Ctrl (or a pinch) zooms, Shift or sideways pans, a plain upright wheel is the page's", () => {
  const e = (/** @type {Partial<import("../../static/js/annotate/wheel.js").WheelLike>} */ o) =>
    ({ deltaX: 0, deltaY: 0, deltaMode: 0, ctrlKey: false, metaKey: false, shiftKey: false, ...o });
  assert.equal(wheelIntent(e({ deltaY: 100 })), null, "plain wheel: the page scrolls");
  assert.equal(wheelIntent(e({ deltaY: -3, deltaMode: 1 })), null);
  assert.equal(wheelIntent(e({ deltaY: 100, ctrlKey: true })), "zoom");
  assert.equal(wheelIntent(e({ deltaY: 2.5, ctrlKey: true })), "zoom", "a pinch step");
  assert.equal(wheelIntent(e({ deltaY: 100, metaKey: true })), "zoom");
  assert.equal(wheelIntent(e({ deltaY: 100, shiftKey: true })), "pan");
  assert.equal(wheelIntent(e({ deltaY: 100, shiftKey: true, ctrlKey: true })), "pan", "Ctrl+Shift pans");
  assert.equal(wheelIntent(e({ deltaX: 40, deltaY: 5 })), "pan", "sideways swipe");
  assert.equal(wheelIntent(e({ deltaX: 0, deltaY: 0, ctrlKey: true })), null);

  const view = { min: 20, max: 60 };
  assert.equal(wheelWindow(view, e({ deltaY: 100 }), 40, 800, 90), null);
  const out = /** @type {{min: number, max: number}} */ (wheelWindow(view, e({ deltaY: 100, ctrlKey: true }), 40, 800, 90));
  assert.ok(close(out.max - out.min, 40 * zoomFactor(100)) && out.max - out.min > 40, "a notch down zooms out");
  assert.ok(zoomFactor(100) > 1.2 && zoomFactor(100) < 1.3, "a notch is about 1.25×");
  const inn = /** @type {{min: number, max: number}} */ (wheelWindow(view, e({ deltaY: -100, ctrlKey: true }), 30, 800, 90));
  assert.ok(inn.max - inn.min < 40, "a notch up zooms in");
  assert.ok(close((30 - inn.min) / (inn.max - inn.min), 0.25), "around the frame under the pointer");
  const pinch = /** @type {{min: number, max: number}} */ (wheelWindow(view, e({ deltaY: -4, ctrlKey: true }), 40, 800, 90));
  assert.ok(pinch.max - pinch.min > 39 && pinch.max - pinch.min < 40, "a pinch step zooms a little");
  assert.deepEqual(wheelWindow(view, e({ deltaY: 200, shiftKey: true }), 40, 800, 90), { min: 30, max: 70 }, "pans by the pixels");
  assert.deepEqual(wheelWindow(view, e({ deltaX: -2, deltaMode: 1 }), 40, 800, 90), { min: 18.4, max: 58.4 }, "lines of 16 px");
  assert.equal(zoomFactor(1e5), 2);
  assert.equal(zoomFactor(-1e5), 0.5);
});
