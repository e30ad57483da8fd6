// Unit tests (node --test, no browser) for the timeline's window arithmetic.
import { test } from "node:test";
import assert from "node:assert/strict";
import { zoomWindow, panWindow } from "../../static/js/annotate/timeline.js";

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
