// Unit tests (node --test, no browser) for the plots' pure parts: episode time ↔ frame, the
// channel layout, |F| and its bounds from per-axis min/max, the time window arithmetic and the
// fetch policy. References are independent: a linear scan for the time mapping, dense sampling
// of each min/max box for the |F| bounds.
import { test } from "node:test";
import assert from "node:assert/strict";
import { timeToFrame, frameToTime, timesToFrames, frameTimes } from "../../static/js/annotate/frametime.js";
import { orderStreams, channelSpecs, wrenchAxis, magnitude, magnitudeBounds } from "../../static/js/annotate/plots/channels.js";
import { clampView, zoomView, panView, wheelView, rangeLabel } from "../../static/js/annotate/plots/view.js";
import { planFetch, windowData, PAD_FRACTION } from "../../static/js/annotate/plots/window.js";
import { formatValue } from "../../static/js/annotate/plots/readout.js";

/** A seeded generator (mulberry32), so a failure can be replayed. */
function rng(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

/** Irregular reference-frame times: 30 fps with jitter and one dropped frame (a 2× gap). */
function jitteredTimes(n, seed = 7) {
  const r = rng(seed);
  const out = [];
  let t = 1_000_000;
  for (let k = 0; k < n; k++) {
    out.push(Math.round(t));
    t += 33_333_333 * (k === n >> 1 ? 2 : 0.8 + 0.4 * r());
  }
  return out;
}

/** The reference: find the frame interval by scanning, interpolate linearly, clamp outside. */
function scanTimeToFrame(t, frameT) {
  if (t <= frameT[0]) return 0;
  if (t >= frameT[frameT.length - 1]) return frameT.length - 1;
  for (let i = 0; i + 1 < frameT.length; i++) {
    if (frameT[i] <= t && t < frameT[i + 1]) return i + (t - frameT[i]) / (frameT[i + 1] - frameT[i]);
  }
  throw new Error("unreachable");
}

const close = (a, b, eps = 1e-9) => Math.abs(a - b) <= eps * Math.max(1, Math.abs(b));

test("timeToFrame matches a linear scan, and frameToTime inverts it", () => {
  const frameT = jitteredTimes(300);
  const r = rng(1);
  const span = frameT[frameT.length - 1] - frameT[0];
  for (let i = 0; i < 2000; i++) {
    const t = frameT[0] - 0.05 * span + r() * 1.1 * span;
    const f = timeToFrame(t, frameT);
    assert.ok(close(f, scanTimeToFrame(t, frameT)), `t=${t}: ${f} vs ${scanTimeToFrame(t, frameT)}`);
    if (t > frameT[0] && t < frameT[frameT.length - 1]) {
      assert.ok(Math.abs(frameToTime(f, frameT) - t) < 1e-3, `round trip at t=${t}`);
    }
  }
  // Integer frames map to their own times exactly, and back.
  for (let k = 0; k < frameT.length; k++) {
    assert.equal(frameToTime(k, frameT), frameT[k]);
    assert.equal(timeToFrame(frameT[k], frameT), k);
  }
});

test("frameToTime clamps outside the episode; degenerate frame tables do not throw", () => {
  const frameT = [100, 200, 300];
  assert.equal(frameToTime(-3, frameT), 100);
  assert.equal(frameToTime(7, frameT), 300);
  assert.equal(frameToTime(1.25, frameT), 225);
  assert.equal(frameToTime(NaN, frameT), 100);
  assert.equal(frameToTime(1, []), 0);
  assert.equal(timeToFrame(150, [100]), 0);
  assert.equal(timeToFrame(NaN, frameT), 0);
});

test("timesToFrames equals timeToFrame sample by sample, also for unsorted input", () => {
  const frameT = jitteredTimes(120, 3);
  const r = rng(2);
  const sorted = Array.from({ length: 700 }, () => frameT[0] - 5e7 + r() * (frameT[119] - frameT[0] + 1e8)).sort((a, b) => a - b);
  const shuffled = [...sorted].sort(() => r() - 0.5);
  for (const ts of [sorted, shuffled]) {
    const got = timesToFrames(ts, frameT);
    ts.forEach((t, i) => assert.ok(close(got[i], timeToFrame(t, frameT)), `sample ${i}`));
  }
});

test("frameTimes: the alignment's, or frames spread evenly over the duration", () => {
  assert.deepEqual(frameTimes({ frame_count: 3 }, { frame_t_ns: [5, 6, 9] }), [5, 6, 9]);
  assert.deepEqual([...frameTimes({ frame_count: 5, duration_ns: 400 }, null)], [0, 100, 200, 300, 400]);
  assert.deepEqual([...frameTimes({ frame_count: 0 }, { frame_t_ns: [] })], [0]);
});

test("charts come in the fixed kind order, titled by kind (with the stream name when a kind repeats)", () => {
  const streams = [
    { name: "gripper", kind: "gripper" }, { name: "misc", kind: "temperature" },
    { name: "ft_left", kind: "wrench" }, { name: "joints", kind: "joint_position" }, { name: "ft_right", kind: "wrench" },
  ];
  assert.deepEqual(orderStreams(streams).map((s) => s.title),
    ["Joint positions", "Force / torque — ft_left", "Force / torque — ft_right", "Gripper", "misc"]);
});

test("wrench channels: names parsed per axis; |F| per sensor with all three forces; torques on their own scale", () => {
  assert.deepEqual(wrenchAxis("left_fx"), { prefix: "left", torque: false, axis: "x" });
  assert.deepEqual(wrenchAxis("torque_z"), { prefix: "", torque: true, axis: "z" });
  assert.equal(wrenchAxis("gripper"), null);
  const { specs, twoScales } = channelSpecs({ name: "ft", kind: "wrench", channel_names: ["fx", "fy", "fz", "tx", "ty", "tz"] });
  assert.equal(twoScales, true);
  assert.deepEqual(specs.map((s) => [s.name, s.scale, s.src]), [
    ["fx", "y", 0], ["fy", "y", 1], ["fz", "y", 2], ["tx", "torque", 3], ["ty", "torque", 4], ["tz", "torque", 5], ["|F|", "y", -1],
  ]);
  assert.deepEqual(specs[6].mag, [0, 1, 2]);
  const two = channelSpecs({ name: "ft", kind: "wrench", channel_names: ["l_fx", "l_fy", "l_fz", "r_fx", "r_fy"] });
  assert.deepEqual(two.specs.filter((s) => s.mag).map((s) => s.name), ["l |F|"], "r lacks fz: no |F|");
  assert.equal(channelSpecs({ name: "j", kind: "joint_position", channel_names: ["fx", "fy", "fz"] }).specs.length, 3);
});

test("magnitude is the Euclidean norm, null where an axis is missing", () => {
  assert.deepEqual(magnitude([[3, null], [4, 1], [12, 1]], 2), [13, null]);
});

test("magnitudeBounds contain |F| over every point of each min/max box, and are attained", () => {
  const r = rng(11);
  const n = 200;
  const mins = [[], [], []];
  const maxs = [[], [], []];
  for (let i = 0; i < n; i++) {
    for (let a = 0; a < 3; a++) {
      const x = (r() - 0.5) * 40;
      const y = x + r() * (i % 3 === 0 ? 30 : 4); // some boxes cross zero, some do not
      mins[a].push(x);
      maxs[a].push(y);
    }
  }
  mins[1][5] = null; // a gap in one axis: no bound
  const [lo, hi] = magnitudeBounds(mins, maxs, n);
  assert.equal(lo[5], null);
  assert.equal(hi[5], null);
  const steps = 12;
  for (let i = 0; i < n; i++) {
    if (i === 5) continue;
    let sMin = Infinity;
    let sMax = 0;
    const axis = (a, s) => mins[a][i] + ((maxs[a][i] - mins[a][i]) * s) / steps;
    // Dense grid over the box, plus zero on each axis whose range holds it.
    const grid = (a) => {
      const v = Array.from({ length: steps + 1 }, (_x, s) => axis(a, s));
      if (mins[a][i] <= 0 && maxs[a][i] >= 0) v.push(0);
      return v;
    };
    const [gx, gy, gz] = [grid(0), grid(1), grid(2)];
    for (const x of gx) for (const y of gy) for (const z of gz) {
      const m = Math.hypot(x, y, z);
      sMin = Math.min(sMin, m);
      sMax = Math.max(sMax, m);
    }
    assert.ok(lo[i] <= sMin + 1e-9 && hi[i] >= sMax - 1e-9, `bucket ${i}: [${lo[i]}, ${hi[i]}] vs sampled [${sMin}, ${sMax}]`);
    // The grid holds the corners and the zero crossings, so the bounds are reached exactly.
    assert.ok(close(lo[i], sMin, 1e-9) && close(hi[i], sMax, 1e-9), `bucket ${i} not tight`);
  }
});

test("clampView keeps a window inside the episode and at least minSpan wide", () => {
  const limits = { maxX: 89, minSpan: 2 };
  assert.deepEqual(clampView(10, 30, limits), [10, 30]);
  assert.deepEqual(clampView(30, 10, limits), [10, 30], "ends in either order");
  assert.deepEqual(clampView(-5, 15, limits), [0, 20], "shifted, not cut");
  assert.deepEqual(clampView(80, 95, limits), [74, 89]);
  assert.deepEqual(clampView(40, 40.5, limits), [39.25, 41.25]);
  assert.deepEqual(clampView(-10, 200, limits), [0, 89]);
  assert.deepEqual(clampView(null, 5, limits), [0, 89]);
  assert.deepEqual(clampView(NaN, 5, limits), [0, 89]);
});

test("zoom anchors on the playhead when it is in view; pan moves by a fraction of the span", () => {
  assert.deepEqual(zoomView({ min: 10, max: 50 }, 0.5, 20), { min: 15, max: 35 });
  assert.deepEqual(zoomView({ min: 10, max: 50 }, 2, 80), { min: -10, max: 70 }, "playhead outside: around the middle");
  assert.deepEqual(panView({ min: 10, max: 50 }, -0.5), { min: -10, max: 30 });
});

test("the wheel zooms around the pointer (at most 2× per event) and pans sideways or with Shift", () => {
  const base = { min: 0, max: 100 };
  const up = wheelView(base, { deltaX: 0, deltaY: -240, deltaMode: 0, shiftKey: false }, 0.25, 500);
  assert.ok(up && close(up.min, 25 - 25 * Math.exp(-0.48)) && close(up.max, 25 + 75 * Math.exp(-0.48)));
  const huge = wheelView(base, { deltaX: 0, deltaY: 5000, deltaMode: 0, shiftKey: false }, 0.5, 500);
  assert.deepEqual(huge, { min: -50, max: 150 }, "capped at 2×");
  assert.deepEqual(wheelView(base, { deltaX: 0, deltaY: 50, deltaMode: 0, shiftKey: true }, 0.5, 500), { min: 10, max: 110 });
  assert.deepEqual(wheelView(base, { deltaX: 3, deltaY: 0, deltaMode: 1, shiftKey: false }, 0.5, 480), { min: 10, max: 110 }, "lines of 16 px");
  assert.equal(wheelView(base, { deltaX: 0, deltaY: 0, deltaMode: 0, shiftKey: false }, 0.5, 500), null);
});

test("the range label names frames and episode seconds", () => {
  assert.equal(rangeLabel({ min: 10.4, max: 20.6 }, [0, 1e8, 2e8].concat(Array.from({ length: 27 }, (_x, i) => (i + 3) * 1e8))),
    "Frames 10–21 of 30 · 1.040 s – 2.060 s");
});

test("fetch policy: a padded window at about a point per pixel, and no refetch while what is held will do", () => {
  const view = { min: 20, max: 60 };
  const want = planFetch(view, 400, 89, null, null);
  assert.ok(want);
  assert.ok(close(want.x0, 20 - 40 * PAD_FRACTION) && close(want.x1, 60 + 40 * PAD_FRACTION));
  assert.equal(want.points, 480, "400 px over the view, 20% more for the pads");
  assert.equal(planFetch(view, 400, 89, null, want), null, "the same request is in flight");
  // Exact samples covering the view: kept, whatever their density.
  assert.equal(planFetch(view, 400, 89, { ...want, points: 37, exact: true }, null), null);
  // Min/max buckets: kept between 0.7 and 1.5 points per pixel in view, refetched outside that.
  assert.equal(planFetch(view, 400, 89, { ...want, exact: false }, null), null);
  assert.ok(planFetch(view, 400, 89, { ...want, points: 300, exact: false }, null), "too coarse");
  assert.ok(planFetch(view, 400, 89, { ...want, points: 800, exact: false }, null), "too fine");
  // A pan within the pads needs nothing; beyond them, a new window.
  assert.equal(planFetch({ min: 17, max: 57 }, 400, 89, { ...want, exact: true }, null), null);
  assert.ok(planFetch({ min: 10, max: 50 }, 400, 89, { ...want, exact: true }, null));
  // Pads stop at the episode; a hidden chart (no width) fetches nothing; points are bounded.
  assert.deepEqual(planFetch({ min: 0, max: 89 }, 600, 89, null, null), { x0: 0, x1: 89, points: 600 });
  assert.equal(planFetch(view, 0, 89, null, null), null);
  assert.equal(planFetch({ min: 0, max: 1 }, 1e6, 89, null, null)?.points, 20000);
});

test("windowData: x in frames; exact values twice, min/max per channel, |F| computed, columns by name", () => {
  const frameT = [0, 100, 200, 300];
  const channels = channelSpecs({ name: "ft", kind: "wrench", channel_names: ["fx", "fy", "fz"] }).specs;
  const exact = windowData({ mode: "exact", t_ns: [50, 250], channel_names: ["fz", "fx", "fy"], values: [[12, 0], [3, 1], [4, 0]] },
    channels, ["fx", "fy", "fz"], frameT);
  assert.equal(exact.n, 2);
  assert.equal(exact.minmax, false);
  assert.deepEqual([...exact.data[0]], [0.5, 2.5]);
  assert.deepEqual(exact.data.slice(1, 3), [[3, 1], [3, 1]], "fx found by name, twice");
  assert.deepEqual(exact.data[7], [13, 1], "|F| from fx, fy, fz");
  const mm = windowData({ mode: "minmax", t_ns: [0], min: [[1], [2], [2]], max: [[1], [2], [2]], bucket_samples: 10 },
    channels, ["fx", "fy", "fz"], frameT);
  assert.deepEqual(mm.data.slice(1), [[1], [1], [2], [2], [2], [2], [3], [3]]);
  const missing = windowData({ mode: "exact", t_ns: [0, 100], values: [[1, 2]] }, channels.slice(0, 2), ["fx", "fy"], frameT);
  assert.deepEqual(missing.data[3], [null, null], "a missing column is all gaps");
});

test("readout values: fixed decimals by magnitude, exponents when tiny or huge, a dash when missing", () => {
  assert.deepEqual([0, 0.5, 3.14159, 123.456, 0.0001234, 123456, null, NaN].map(formatValue),
    ["0.0000", "0.5000", "3.142", "123.5", "1.23e-4", "1.23e+5", "—", "—"]);
});
