// @ts-check
/**
 * The painters of the reconcile player's timeline canvas (`lanes.js` owns the canvas, the
 * window and the input): the frame ruler, one annotator's lane, the difference markers. Each
 * draws from what it is given and keeps nothing, so `lanes.js` repaints the whole canvas
 * whenever the playhead, the window or the highlighted difference changes.
 */

import { diffSpan, fitLabels, rulerTicks } from "./diffs.js";

/** @typedef {import("./diffs.js").Difference} Difference */
/**
 * @typedef {{width: number, view: {min: number, max: number}, x: (frame: number) => number}} Geometry
 *   the canvas's CSS width, the window shown and the x (px) of a frame
 */

/** Left of the lanes: their names. */
export const GUTTER = 112;
export const RULER_H = 20;
export const DIFF_H = 18;
export const LANE_H = 36;
// The annotate timeline's phase colours, so a phase looks the same on both pages.
const PALETTE = ["#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#76b7b2", "#edc948", "#b07aa1", "#ff9da7", "#9c755f"];
const EVENT_COLOUR = /** @type {Record<string, string>} */ ({ first_contact: "#d62728", stable_grasp: "#2ca02c", release: "#1f77b4" });
const DIFF = "#c0181b";

/**
 * The frame ruler: round frame numbers, labelled.
 * @param {CanvasRenderingContext2D} ctx
 * @param {Geometry} g
 */
export function paintRuler(ctx, g) {
  const w = g.width;
  ctx.fillStyle = "#e3e8ed";
  ctx.fillRect(0, 0, w, RULER_H);
  ctx.fillStyle = "#445";
  ctx.fillText("frame", 6, 13);
  ctx.strokeStyle = "#99a";
  const v = g.view;
  const { ticks } = rulerTicks(v.min, v.max, w - GUTTER);
  for (const k of ticks) {
    const x = Math.round(g.x(k)) + 0.5;
    ctx.beginPath();
    ctx.moveTo(x, RULER_H - 6);
    ctx.lineTo(x, RULER_H);
    ctx.stroke();
    ctx.fillText(String(k), x + 3, 13);
  }
}

/**
 * One annotator's lane of one arm: segments, then events below them, then the marks that
 * are differences outlined in red, and the current difference's stretch in yellow.
 * @param {CanvasRenderingContext2D} ctx
 * @param {Geometry} g
 * @param {{lane: import("./diffs.js").Lane, marks: import("./diffs.js").Marks, diffs: readonly Difference[],
 *   phases: readonly string[]}} what
 * @param {number} top
 * @param {Difference | null} cur
 */
export function paintLane(ctx, g, { lane, marks, diffs, phases }, top, cur) {
  const w = g.width;
  ctx.fillStyle = lane.side % 2 === 0 ? "#fff" : "#eef1f4";
  ctx.fillRect(GUTTER, top + 1, w - GUTTER, LANE_H - 2);
  if (cur && cur.arm === lane.arm) {
    const [lo, hi] = diffSpan(cur);
    ctx.fillStyle = "rgba(237, 201, 72, 0.45)";
    ctx.fillRect(g.x(lo), top, Math.max(3, g.x(hi) - g.x(lo)), LANE_H);
  }
  ctx.fillStyle = "#223";
  ctx.font = "600 11px system-ui, sans-serif";
  ctx.fillText(lane.label, 6, top + LANE_H / 2 + 4, GUTTER - 10);
  ctx.font = "11px system-ui, sans-serif";
  ctx.save();
  ctx.beginPath();
  ctx.rect(GUTTER, top, w - GUTTER, LANE_H);
  ctx.clip();
  for (const seg of marks.segments.filter((s) => (s.arm ?? null) === lane.arm)) {
    const x0 = g.x(seg.start_frame);
    const x1 = g.x(seg.end_frame);
    ctx.fillStyle = PALETTE[Math.max(0, phases.indexOf(seg.phase)) % PALETTE.length];
    ctx.fillRect(x0, top + 3, Math.max(1, x1 - x0), 18);
    ctx.fillStyle = "#1b1f24";
    ctx.fillRect(x0, top + 2, 1.5, 20);
    ctx.fillStyle = "#fff";
    const text = `${seg.phase} ${seg.start_frame}–${seg.end_frame}`;
    if (x1 - x0 > ctx.measureText(text).width + 8) ctx.fillText(text, Math.max(x0, GUTTER) + 5, top + 16);
  }
  const events = marks.events.filter((e) => (e.arm ?? null) === lane.arm).sort((p, q) => p.frame - q.frame);
  const labels = fitLabels(
    events.map((ev) => ({ x: g.x(ev.frame + 0.5), full: `${ev.type.replace("_", " ")} ${ev.frame}`, short: String(ev.frame) })),
    (t) => ctx.measureText(t).width,
  );
  events.forEach((ev, i) => {
    const x = g.x(ev.frame + 0.5);
    ctx.fillStyle = EVENT_COLOUR[ev.type] ?? "#555";
    ctx.beginPath();
    ctx.moveTo(x, top + 22);
    ctx.lineTo(x - 5, top + 32);
    ctx.lineTo(x + 5, top + 32);
    ctx.closePath();
    ctx.fill();
    ctx.fillStyle = "#223";
    const label = labels[i];
    if (label) ctx.fillText(label, x + 7, top + 32);
  });
  // The differences' marks on this side: a red bar at a boundary, a ring round an event,
  // a red frame round a phase stretch.
  ctx.strokeStyle = DIFF;
  ctx.fillStyle = DIFF;
  ctx.lineWidth = 2;
  for (const d of diffs) {
    if (d.arm !== lane.arm) continue;
    const f = lane.side === 0 ? d.a : lane.side === 1 ? d.b : null;
    if (lane.side > 1) continue;
    if (d.kind === "phase") {
      ctx.strokeRect(g.x(d.a ?? 0), top + 3, g.x(d.b ?? 0) - g.x(d.a ?? 0), 18);
    } else if (f !== null && d.kind === "boundary") {
      ctx.fillRect(g.x(f) - 1.5, top + 1, 3, 22);
    } else if (f !== null) {
      ctx.beginPath();
      ctx.arc(g.x(f + 0.5), top + 28.5, 7.5, 0, 2 * Math.PI);
      ctx.stroke();
    }
  }
  ctx.lineWidth = 1;
  ctx.restore();
}

/**
 * The difference row: a diamond at each difference's frame (the current one larger, with its
 * number), and a line joining A's and B's marks of a pair placed apart.
 * @param {CanvasRenderingContext2D} ctx
 * @param {Geometry} g
 * @param {readonly Difference[]} diffs
 * @param {Difference | null} cur
 */
export function paintMarkers(ctx, g, diffs, cur) {
  const w = g.width;
  const y = RULER_H + DIFF_H / 2;
  ctx.fillStyle = "#fbeaea";
  ctx.fillRect(GUTTER, RULER_H, w - GUTTER, DIFF_H);
  ctx.fillStyle = "#7a1a1a";
  ctx.fillText(`differences ${diffs.length}`, 6, y + 4, GUTTER - 10);
  ctx.save();
  ctx.beginPath();
  ctx.rect(GUTTER, RULER_H, w - GUTTER, DIFF_H);
  ctx.clip();
  diffs.forEach((d, i) => {
    const [lo, hi] = diffSpan(d);
    const on = d === cur;
    ctx.strokeStyle = DIFF;
    ctx.beginPath();
    ctx.moveTo(g.x(lo + 0.5), y);
    ctx.lineTo(g.x(hi - 0.5), y);
    ctx.stroke();
    const x = g.x(d.frame + 0.5);
    const r = on ? 7 : 5;
    ctx.fillStyle = on ? "#edc948" : DIFF;
    ctx.beginPath();
    ctx.moveTo(x, y - r);
    ctx.lineTo(x + r, y);
    ctx.lineTo(x, y + r);
    ctx.lineTo(x - r, y);
    ctx.closePath();
    ctx.fill();
    if (on) {
      ctx.strokeStyle = DIFF;
      ctx.stroke();
      ctx.fillStyle = "#7a1a1a";
      ctx.fillText(`${i + 1}/${diffs.length}`, x + 10, y + 4);
    }
  });
  ctx.restore();
}
