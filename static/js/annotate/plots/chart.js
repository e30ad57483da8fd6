// @ts-check
/**
 * One chart: its card (`card.js`) and its uPlot instance. x is the fractional reference-frame index (`time: false`); every chart
 * has the same plot-area insets, so one frame sits at the same x on all of them. The current
 * frame is a vertical line in an overlay moved with a CSS transform (no redraw). Each canvas
 * redraw is recorded as `performance.measure("plot-redraw")`. Inputs go to the callbacks the
 * plots pass in; the chart holds no time window of its own.
 */
// @ts-expect-error -- tsc cannot resolve a site-absolute URL (the browser can); typed just below.
import uPlotModule from "/static/vendor/uplot/uPlot.esm.js";
import { channelSpecs } from "./channels.js";
import { el, buildCard, setChannel } from "./card.js";

/** @typedef {import("../../../vendor/uplot/uPlot.esm.js").default} UPlot */
/** @type {typeof import("../../../vendor/uplot/uPlot.esm.js").default} */
const uPlot = uPlotModule;

/**
 * @typedef {import("./card.js").Channel} Channel
 * @typedef {{
 *   stream: import("./channels.js").StreamInfo, title: string, card: HTMLElement, plotEl: HTMLElement,
 *   head: HTMLElement, toggle: HTMLButtonElement, moveUp: HTMLButtonElement, moveDown: HTMLButtonElement, body: HTMLElement,
 *   statusEl: HTMLElement, sampleEl: HTMLElement, overlay: HTMLElement, u: UPlot,
 *   channels: Channel[], mode: "exact" | "minmax", visible: boolean, scaleStale: boolean,
 *   dragging: boolean, down: {x: number, y: number} | null, markName: string
 * }} Chart
 * @typedef {{
 *   list: HTMLElement, root: HTMLElement, markName: string, syncKey: string, frameCount: number,
 *   clamp: (min: number | null, max: number | null) => [number, number],
 *   frame: () => number,
 *   onWheel: (chart: Chart, e: WheelEvent) => void, onRange: (min: number, max: number) => void,
 *   onFit: () => void, onSeek: (frame: number) => void,
 * }} ChartContext
 */

const FRAME_INCRS = [1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 2500, 5000,
  1e4, 2e4, 25e3, 5e4, 1e5, 2e5, 25e4, 5e5, 1e6, 2e6, 5e6, 1e7];
const AXIS_FONT = "11px system-ui, -apple-system, \"Segoe UI\", Roboto, sans-serif";
const AXIS_LABEL_FONT = "600 11px system-ui, -apple-system, \"Segoe UI\", Roboto, sans-serif";
const Y_AXIS_SIZE = 58;
const RIGHT_AXIS_SIZE = 46;
const AXIS_LABEL_SIZE = 14;
const RIGHT_PAD = 8;
/** Horizontal space around every chart's plot area: y axis and label, right axis and label, pad. */
const PLOT_INSETS = Y_AXIS_SIZE + AXIS_LABEL_SIZE + RIGHT_AXIS_SIZE + AXIS_LABEL_SIZE + RIGHT_PAD;
/** A press that moves less than this (px) is a click (seek), not a range drag. */
const DRAG_PX = 5;
const MEASURE_CAP = 5000;
let measures = 0;

/**
 * @param {string} hex  "#rrggbb"
 * @param {number} alpha
 */
function withAlpha(hex, alpha) {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255}, ${(n >> 8) & 255}, ${n & 255}, ${alpha})`;
}

/**
 * Y tick labels with as many decimals as the tick increment needs (uPlot's default stops at 3).
 * @param {UPlot} _u
 * @param {number[]} splits
 * @param {number} _axis
 * @param {number} _space
 * @param {number} incr
 * @returns {string[]}
 */
function tickValues(_u, splits, _axis, _space, incr) {
  let d = 0;
  while (d < 12 && Math.abs(incr * 10 ** d - Math.round(incr * 10 ** d)) > 1e-6 * incr * 10 ** d) d++;
  return splits.map((v) => (Math.abs(v) >= 1e6 ? v.toExponential(1) : v.toFixed(d)));
}

/**
 * uPlot's series, bands and axes for the channels: per channel a line (exact values, or the
 * minimum) and a max line filled to it as a band in min/max mode.
 * @param {Channel[]} channels
 * @param {boolean} twoScales
 */
function plotOptions(channels, twoScales) {
  /** @type {Record<string, unknown>[]} */
  const series = [{}];
  /** @type {{series: [number, number], fill: string}[]} */
  const bands = [];
  channels.forEach((ch, i) => {
    const common = {
      label: ch.name, stroke: ch.color, scale: ch.scale, width: ch.mag ? 1.6 : 1.25, points: { show: false }, spanGaps: false,
    };
    series.push({ ...common, dash: ch.dash ?? undefined });
    series.push({ ...common, label: `${ch.name} max`, width: 1, show: false, dash: ch.dash ?? undefined });
    bands.push({ series: [2 + 2 * i, 1 + 2 * i], fill: withAlpha(ch.color, ch.mag ? 0.12 : 0.2) });
  });
  const grid = { stroke: "#e8ecf0", width: 1 };
  const ticks = { stroke: "#d3d9e0", width: 1, size: 4 };
  /** @type {Record<string, unknown>[]} */
  const axes = [
    {
      scale: "x", stroke: "#5d6b78", font: AXIS_FONT, grid, ticks, size: 28, space: 70, incrs: FRAME_INCRS,
      values: (/** @type {UPlot} */ _u, /** @type {number[]} */ splits) => splits.map((v) => String(Math.round(v))),
    },
    {
      scale: "y", stroke: "#5d6b78", font: AXIS_FONT, labelFont: AXIS_LABEL_FONT, grid, ticks,
      size: Y_AXIS_SIZE, label: twoScales ? "force" : undefined, labelSize: twoScales ? AXIS_LABEL_SIZE : 0,
      values: tickValues,
    },
  ];
  if (twoScales) {
    axes.push({
      scale: "torque", side: 1, stroke: "#5d6b78", font: AXIS_FONT, labelFont: AXIS_LABEL_FONT,
      grid: { show: false }, ticks, size: RIGHT_AXIS_SIZE, label: "torque", labelSize: AXIS_LABEL_SIZE,
      values: tickValues,
    });
  }
  return { series, bands, axes };
}

/**
 * Builds one chart for `stream` into `ctx.list`.
 * @param {import("./channels.js").StreamInfo} stream
 * @param {string} title
 * @param {ChartContext} ctx
 * @returns {Chart}
 */
export function createChart(stream, title, ctx) {
  const { specs, twoScales } = channelSpecs(stream);
  const { card, head, toggle, up, down, body, statusEl, sampleEl, plotEl, legend, channels } =
    buildCard(stream, title, specs, ctx);
  /** @type {Chart} */
  const chart = /** @type {any} */ ({
    stream, title, card, head, toggle, moveUp: up, moveDown: down, body, plotEl, statusEl, sampleEl, channels, mode: "exact",
    visible: false, scaleStale: true, dragging: false, down: null, markName: ctx.markName,
  });
  for (const ch of channels) {
    ch.toggle.addEventListener("click", () => {
      setChannel(ch, !ch.on);
      syncShown(chart);
    });
  }
  if (specs.length > 2) {
    const actions = el("span", "plot-legend-actions");
    for (const [text, on] of /** @type {[string, boolean][]} */ ([["All", true], ["None", false]])) {
      const b = el("button", "plots-btn plots-btn-small", text);
      b.type = "button";
      b.setAttribute("aria-label", `${on ? "Show" : "Hide"} every channel of ${title}`);
      b.addEventListener("click", () => {
        for (const ch of chart.channels) setChannel(ch, on);
        syncShown(chart);
      });
      actions.append(b);
    }
    legend.append(actions);
  }
  const { series, bands, axes } = plotOptions(channels, twoScales);
  const leftInset = twoScales ? 0 : AXIS_LABEL_SIZE;
  const rightInset = twoScales ? 0 : RIGHT_AXIS_SIZE + AXIS_LABEL_SIZE;
  const { width, height } = chartSize(chart, ctx);
  const u = new uPlot({
    width, height, padding: [10, rightInset + RIGHT_PAD, 0, leftInset],
    legend: { show: false }, select: { show: true },
    scales: {
      x: {
        time: false, auto: false,
        range: (/** @type {UPlot} */ _u, /** @type {number|null} */ min, /** @type {number|null} */ max) => ctx.clamp(min, max),
      },
      y: { auto: true },
      torque: { auto: true },
    },
    series, bands, axes,
    cursor: {
      x: true, y: false, points: { show: false },
      drag: { x: true, y: false, setScale: false, dist: DRAG_PX },
      bind: { dblclick: () => null },
      // Hover position only: the time window is the store's, not uPlot's sync.
      sync: { key: ctx.syncKey, setSeries: false, scales: ["x", null], filters: { pub: (/** @type {string} */ type) => type === "mousemove" } },
    },
    hooks: {
      drawClear: [() => performance.mark(chart.markName)],
      draw: [(/** @type {UPlot} */ self) => {
        recordRedraw(chart, self);
        if (chart.overlay) placeCursor(chart, ctx.frame());
      }],
      setSelect: [(/** @type {UPlot} */ self) => onSelect(chart, self, ctx)],
    },
  }, series.map(() => []), plotEl);
  chart.u = u;
  const overlay = el("div", "plot-frame-cursor");
  overlay.hidden = true;
  u.over.append(overlay);
  chart.overlay = overlay;
  bindPointer(chart, ctx);
  if (!stream.sample_count && stream.sample_count !== undefined) statusEl.textContent = "no samples";
  return chart;
}

/**
 * Wheel (the plots decide which wheel events are theirs: a plain wheel scrolls the stack),
 * double-click (fit) and click (seek) on the plot area; drags are uPlot's selection.
 * @param {Chart} chart
 * @param {ChartContext} ctx
 */
function bindPointer(chart, ctx) {
  const u = chart.u;
  u.over.addEventListener("wheel", (e) => ctx.onWheel(chart, e), { passive: false });
  u.over.addEventListener("dblclick", () => ctx.onFit());
  u.over.addEventListener("pointerdown", (e) => {
    if (e.button === 0) {
      chart.down = { x: e.clientX, y: e.clientY };
      chart.dragging = true;
    }
  });
  u.over.addEventListener("pointerup", (e) => {
    const down = chart.down;
    chart.down = null;
    if (!down || e.button !== 0) return;
    if (Math.abs(e.clientX - down.x) >= DRAG_PX || Math.abs(e.clientY - down.y) >= DRAG_PX) return;
    const rect = u.over.getBoundingClientRect();
    const x = u.posToVal(e.clientX - rect.left, "x");
    ctx.onSeek(Math.min(ctx.frameCount - 1, Math.max(0, Math.round(x))));
  });
}

/**
 * uPlot's drag selection (its own zoom is off): the selected range becomes the time window.
 * @param {Chart} chart
 * @param {UPlot} u
 * @param {ChartContext} ctx
 */
function onSelect(chart, u, ctx) {
  if (!chart.dragging) return;
  chart.dragging = false;
  const { left, width } = u.select;
  u.setSelect({ left: 0, top: 0, width: 0, height: 0 }, false);
  if (width < DRAG_PX) return;
  ctx.onRange(u.posToVal(left, "x"), u.posToVal(left + width, "x"));
}

/**
 * Shows each channel's series per its toggle: the max series only in min/max mode.
 * @param {Chart} chart
 * @param {boolean} [batch]  wrap in u.batch (false when already inside one)
 */
export function syncShown(chart, batch = true) {
  const u = chart.u;
  const apply = () => {
    chart.channels.forEach((ch, i) => {
      const lo = 1 + 2 * i;
      const hi = 2 + 2 * i;
      const hiOn = ch.on && chart.mode === "minmax";
      if (u.series[lo].show !== ch.on) u.setSeries(lo, { show: ch.on });
      if (u.series[hi].show !== hiOn) u.setSeries(hi, { show: hiOn });
    });
  };
  if (batch) u.batch(apply);
  else apply();
}

/**
 * Shows fetched columns (`windowData`) and says what they are in the status.
 * @param {Chart} chart
 * @param {{data: ArrayLike<number | null>[], n: number, minmax: boolean}} w
 * @param {number | undefined} bucketSamples
 */
export function showData(chart, w, bucketSamples) {
  chart.mode = w.minmax ? "minmax" : "exact";
  chart.card.classList.remove("is-error");
  chart.card.classList.toggle("is-minmax", w.minmax);
  chart.u.batch(() => {
    syncShown(chart, false);
    chart.u.setData(/** @type {any} */ (w.data));
  });
  if (w.n === 0) chart.statusEl.textContent = "no samples in view";
  else if (w.minmax) chart.statusEl.textContent = `min/max · ${bucketSamples ?? "?"} samples per point`;
  else chart.statusEl.textContent = `exact · ${w.n} samples`;
}

/**
 * Sets the chart's x scale to the time window.
 * @param {Chart} chart
 * @param {import("../store.js").Window} view
 */
export function applyScale(chart, view) {
  chart.scaleStale = false;
  chart.u.setSelect({ left: 0, top: 0, width: 0, height: 0 }, false);
  chart.u.setScale("x", { min: view.min, max: view.max });
}

/**
 * Moves the frame cursor to `frame`, hidden when the frame is outside the chart's window.
 * @param {Chart} chart
 * @param {number} frame
 */
export function placeCursor(chart, frame) {
  const u = chart.u;
  const sx = u.scales.x;
  const inside = sx.min !== null && sx.min !== undefined && sx.max !== null && sx.max !== undefined
    && frame >= sx.min && frame <= sx.max;
  if (inside) chart.overlay.style.transform = `translateX(${u.valToPos(frame, "x")}px)`;
  if (chart.overlay.hidden === inside) chart.overlay.hidden = !inside;
}

/**
 * @param {Chart} chart
 * @param {{list: HTMLElement, root: HTMLElement}} ctx
 * @returns {{width: number, height: number}}
 */
export function chartSize(chart, ctx) {
  const width = Math.floor(chart.plotEl.clientWidth || ctx.list.clientWidth || ctx.root.clientWidth || 600);
  const fromCss = parseFloat(getComputedStyle(chart.card).getPropertyValue("--plot-height"));
  return { width: Math.max(120, width), height: Number.isFinite(fromCss) && fromCss > 40 ? fromCss : 200 };
}

/**
 * The plot area's width in CSS pixels. Every chart has the same fixed insets (see
 * `createChart`); uPlot's own bbox leaves out axes that it hides while a chart has no data yet.
 * @param {Chart} chart
 */
export function plotWidth(chart) {
  return chart.u.width - PLOT_INSETS;
}

/**
 * @param {Chart} chart
 * @param {UPlot} u
 */
function recordRedraw(chart, u) {
  try {
    performance.measure("plot-redraw", {
      start: chart.markName,
      detail: { stream: chart.stream.name, points: u.data[0]?.length ?? 0, mode: chart.mode },
    });
    performance.clearMarks(chart.markName);
    if (++measures > MEASURE_CAP) {
      performance.clearMeasures("plot-redraw");
      measures = 0;
    }
  } catch {
    // The start mark is missing (cleared elsewhere): nothing to record.
  }
}
