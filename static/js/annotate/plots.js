// @ts-check
/**
 * Sensor plots of the annotate page: one uPlot chart per stream (order and channels:
 * `plots/channels.js`; one chart: `plots/chart.js`), all on one time window, the store's
 * `views.plots`.
 *
 * - Ctrl+wheel (or a pinch) zooms around the pointer, Shift+wheel or a sideways wheel pans, a
 *   plain wheel scrolls the stack (`wheel.js`); drag selects a range, double-click fits, and a
 *   toolbar has −, +, Fit, ◀, ▶: each computes a window (`plots/view.js`) and dispatches
 *   `setView`; the charts follow the store's `viewChanged`.
 * - The cards are a stack (`plots/stack.js`): the streams the protocol's marks are found on
 *   (force/torque, gripper) first by default, each collapsible and movable, the order and the
 *   collapsed ones kept per `storageKey`. A collapsed chart fetches nothing.
 * - After each change of the window (debounced) every visible chart refetches what the fetch
 *   policy asks for (`plots/window.js`): min/max buckets when zoomed out, exact samples when
 *   zoomed in, superseded responses dropped.
 * - A click on a chart dispatches `seek`. The page's paint calls `setFrame` with the current
 *   frame: the cursor moves (no refetch, no redraw) and the readout follows (`plots/readout.js`).
 */

import { frameTimes } from "./frametime.js";
import { orderStreams, protocolKinds } from "./plots/channels.js";
import { bindStack } from "./plots/stack.js";
import { wheelIntent } from "./wheel.js";
import { clampView, zoomView, panView, wheelView, rangeLabel } from "./plots/view.js";
import { WindowLoader, windowData } from "./plots/window.js";
import { Readout } from "./plots/readout.js";
import { createChart, applyScale, placeCursor, showData, chartSize, plotWidth } from "./plots/chart.js";
import { el, buildToolbar } from "./plots/card.js";

/**
 * @typedef {import("./plots/chart.js").Chart} Chart
 * @typedef {{chart: Chart, loader: WindowLoader, seen: boolean, collapsed: boolean}} Entry
 *   `seen`: the card is near the viewport (IntersectionObserver)
 */

const FETCH_DEBOUNCE_MS = 60;
let instances = 0;

/**
 * Renders the sensor plots of one episode into `root`.
 * @param {HTMLElement} root  an empty container (the page gives it id="plots")
 * @param {{episode: any, alignment: any, store: import("./store.js").Store,
 *   storageKey?: string | null, protocol?: {events?: string[]} | null}} opts
 *   `storageKey`: where the stack's order and collapsed charts are kept in localStorage (none:
 *   not kept); `protocol`: whose marks' streams go first (default: the store's)
 * @returns {{ setFrame(frame: number): void, resize(): void, destroy(): void }}
 */
export function createPlots(root, { episode, alignment, store, storageKey = null, protocol }) {
  const instance = ++instances;
  const frameT = frameTimes(episode, alignment);
  const frameCount = frameT.length;
  const maxX = Math.max(1, frameCount - 1);
  const limits = { maxX, minSpan: Math.min(maxX, 2) };
  const view = () => store.views.plots;
  /** Wheel input waiting for the next animation frame (wheel events come faster than frames). */
  let queued = /** @type {import("./store.js").Window | null} */ (null);
  let viewRaf = 0;
  let fetchTimer = 0;
  let frame = 0; // the frame the cursors show
  let destroyed = false;

  root.classList.add("cairn-plots");
  root.replaceChildren();
  const { toolbar, rangeEl } = buildToolbar([
    ["−", "Zoom out", () => show(zoomView(view(), 2, frame))],
    ["+", "Zoom in", () => show(zoomView(view(), 0.5, frame))],
    ["Fit", "Show the whole episode", () => setView(0, maxX)],
    ["◀", "Pan earlier", () => show(panView(view(), -0.5))],
    ["▶", "Pan later", () => show(panView(view(), 0.5))],
  ]);
  const list = el("div", "plots-list");
  root.append(toolbar, list);

  const ctx = {
    list, root, syncKey: `cairn-plots-${instance}`, frameCount, markName: "",
    clamp: (/** @type {number | null} */ min, /** @type {number | null} */ max) => clampView(min, max, limits),
    frame: () => frame,
    onWheel,
    onRange: setView,
    onFit: () => setView(0, maxX),
    onSeek: (/** @type {number} */ k) => store.dispatch({ type: "seek", frame: k }),
  };
  const streams = Array.isArray(episode.streams) ? episode.streams : [];
  const first = protocolKinds(protocol === undefined ? store.protocol : protocol);
  const entries = orderStreams(streams, first).map(({ stream, title }, i) => {
    const chart = createChart(stream, title, { ...ctx, markName: `plot-redraw-start:${instance}:${i}` });
    const loader = new WindowLoader(episode.id, stream.name, frameT, {
      busy: (on) => chart.card.classList.toggle("is-loading", on),
      data: (body) => showData(chart, windowData(body, chart.channels, stream.channel_names, frameT), body.bucket_samples),
      error: (message) => {
        chart.statusEl.textContent = `could not load: ${message}`;
        chart.card.classList.add("is-error");
      },
    });
    return { chart, loader, seen: false, collapsed: false };
  });
  const charts = entries.map((e) => e.chart);
  if (charts.length === 0) list.append(el("p", "plots-empty", "This episode has no sensor streams."));
  const readout = new Readout(episode.id, charts);
  const stackItems = charts.map((c) => ({
    name: c.stream.name, card: c.card, head: c.head, toggle: c.toggle, up: c.moveUp, down: c.moveDown,
  }));
  bindStack(list, stackItems, {
    storageKey,
    onCollapse: (name, on) => {
      const entry = entries.find((e) => e.chart.stream.name === name);
      if (!entry) return;
      entry.collapsed = on;
      entry.chart.body.hidden = on;
      if (on) entry.loader.cancel();
      else resizeChart(entry.chart);
      setVisible(entry, entry.seen);
    },
  });

  const io = typeof IntersectionObserver === "function"
    ? new IntersectionObserver((seen) => {
      for (const s of seen) {
        const entry = entries.find((e) => e.chart.card === s.target);
        if (entry) setVisible(entry, s.isIntersecting);
      }
    }, { rootMargin: "200px 0px" })
    : null;
  for (const entry of entries) {
    if (io) io.observe(entry.chart.card);
    else setVisible(entry, true);
  }
  const ro = typeof ResizeObserver === "function" ? new ResizeObserver(() => resize()) : null;
  ro?.observe(root);
  const unsubscribe = store.subscribe((c) => {
    if (!c.viewChanged.includes("plots") || destroyed) return;
    for (const chart of charts) {
      if (chart.visible) applyScale(chart, view());
      else chart.scaleStale = true;
    }
    rangeEl.textContent = rangeLabel(view(), frameT);
    scheduleFetch();
  });
  setView(0, maxX);
  rangeEl.textContent = rangeLabel(view(), frameT);
  setFrame(0);

  /** @param {import("./store.js").Window} w */
  function show(w) {
    setView(w.min, w.max);
  }

  /**
   * Sets the plots' time window (clamped to the episode).
   * @param {number} min
   * @param {number} max
   */
  function setView(min, max) {
    if (destroyed) return;
    const [a, b] = clampView(min, max, limits);
    queued = null;
    store.dispatch({ type: "setView", window: "plots", min: a, max: b });
  }

  /**
   * @param {Chart} chart
   * @param {WheelEvent} e
   */
  function onWheel(chart, e) {
    if (!wheelIntent(e)) return; // a plain wheel scrolls the stack
    e.preventDefault();
    const rect = chart.u.over.getBoundingClientRect();
    if (rect.width <= 0) return;
    const next = wheelView(queued ?? view(), e, (e.clientX - rect.left) / rect.width, rect.width);
    if (!next) return;
    const [a, b] = clampView(next.min, next.max, limits);
    queued = { min: a, max: b };
    if (!viewRaf) {
      viewRaf = requestAnimationFrame(() => {
        viewRaf = 0;
        if (queued) setView(queued.min, queued.max);
      });
    }
  }

  /**
   * A chart is drawn and fetched for while it is near the viewport and not collapsed.
   * @param {Entry} entry
   * @param {boolean} seen  whether the card is near the viewport
   */
  function setVisible(entry, seen) {
    entry.seen = seen;
    const visible = seen && !entry.collapsed;
    entry.chart.visible = visible;
    if (!visible || destroyed) return;
    if (entry.chart.scaleStale) applyScale(entry.chart, view());
    maybeFetch(entry);
  }

  function scheduleFetch() {
    clearTimeout(fetchTimer);
    fetchTimer = window.setTimeout(() => entries.forEach(maybeFetch), FETCH_DEBOUNCE_MS);
  }

  /** @param {Entry} entry */
  function maybeFetch({ chart, loader }) {
    if (destroyed || !chart.visible || chart.stream.sample_count === 0) return;
    loader.update(view(), plotWidth(chart), maxX);
  }

  /** @param {number} k  reference-frame index */
  function setFrame(k) {
    if (destroyed) return;
    const next = Math.min(frameCount - 1, Math.max(0, Math.round(Number(k) || 0)));
    const changed = next !== frame;
    frame = next;
    for (const chart of charts) placeCursor(chart, frame);
    // One request has every stream's values: none while every chart is collapsed.
    if ((changed || !readout.started) && entries.some((e) => !e.collapsed)) readout.request(frame);
  }

  function resize() {
    if (destroyed) return;
    for (const chart of charts) resizeChart(chart);
    scheduleFetch();
  }

  /** @param {Chart} chart  fits the chart to its card (not while collapsed: it has no width) */
  function resizeChart(chart) {
    const { width, height } = chartSize(chart, ctx);
    if (chart.plotEl.clientWidth <= 0) return;
    if (width !== chart.u.width || height !== chart.u.height) {
      chart.u.setSize({ width, height });
      chart.u.setCursor({ left: -10, top: -10 }); // uPlot would rescale a stale hover line
    }
  }

  function destroy() {
    if (destroyed) return;
    destroyed = true;
    unsubscribe();
    clearTimeout(fetchTimer);
    if (viewRaf) cancelAnimationFrame(viewRaf);
    io?.disconnect();
    ro?.disconnect();
    readout.close();
    for (const { chart, loader } of entries) {
      loader.cancel();
      chart.u.destroy();
      performance.clearMarks(chart.markName);
    }
    root.replaceChildren();
    root.classList.remove("cairn-plots");
  }

  return { setFrame, resize, destroy };
}
