// @ts-check
/**
 * Sensor plots of the annotate page: one uPlot chart per stream, in the order joint positions,
 * joint velocities, force/torque, gripper, then every other stream.
 *
 * - The x axis of every chart is the fractional reference-frame index (sample times are mapped
 *   through `alignment.frame_t_ns`), so the integer frame index is the position everywhere.
 * - Zoom and pan are shared: wheel zooms around the pointer (shift+wheel or a sideways wheel
 *   pans), drag selects a range, double-click fits, and a toolbar has −, +, Fit, ◀, ▶.
 * - After each change of the time window (debounced) every visible chart refetches its window
 *   with `max_points` ≈ its width in pixels: min/max buckets when zoomed out (drawn as a band),
 *   exact samples when zoomed in (drawn as a line). Superseded responses are dropped.
 * - The current frame (`setFrame`) is a vertical line in an overlay per chart, moved with a CSS
 *   transform: no refetch and no canvas redraw.
 * - The numeric readout (in each chart's legend) comes from `/frames/{k}/values`, at most one
 *   request in flight, always ending on the latest frame.
 * - Each canvas redraw is recorded as `performance.measure("plot-redraw")`.
 * Text from data is only ever set with `textContent`; nothing inline (the page has a strict CSP).
 */
// @ts-expect-error -- tsc cannot resolve a site-absolute URL (the browser can); typed just below.
import uPlotModule from "/static/vendor/uplot/uPlot.esm.js";

/** @typedef {import("../../vendor/uplot/uPlot.esm.js").default} UPlot */
/** @typedef {import("../../vendor/uplot/uPlot.esm.js").AlignedData} AlignedData */
/** @type {typeof import("../../vendor/uplot/uPlot.esm.js").default} */
const uPlot = uPlotModule;

/**
 * @typedef {{name: string, kind: string, channel_names?: string[], rate_hz?: number,
 *   sample_count?: number, value_type?: string}} StreamInfo
 * @typedef {{stream?: string, channel_names?: string[], mode: string, t_ns: number[],
 *   first_index?: number, values?: (number | null)[][], bucket_samples?: number,
 *   min?: (number | null)[][], max?: (number | null)[][]}} StreamWindow
 * @typedef {{sample_index: number, t_ns: number, channel_names?: string[],
 *   values: (number | null)[]}} SampleAt
 * @typedef {{frame: number, t_ns: number, streams: Record<string, SampleAt>}} FrameValues
 * @typedef {{min: number, max: number}} View
 * @typedef {{x0: number, x1: number, points: number}} Want
 * @typedef {{
 *   name: string, color: string, scale: string, dash: number[] | null,
 *   src: number, mag: number[] | null, on: boolean,
 *   toggle: HTMLButtonElement, value: HTMLElement
 * }} Channel
 *   `src`: the stream channel shown (-1 for a computed |F|); `mag`: the fx, fy, fz channels of
 *   a computed |F|. Series `1 + 2i` is channel i's exact values or minimum, `2 + 2i` its maximum.
 * @typedef {{
 *   stream: StreamInfo, title: string, card: HTMLElement, plotEl: HTMLElement,
 *   statusEl: HTMLElement, sampleEl: HTMLElement, overlay: HTMLElement, u: UPlot,
 *   channels: Channel[], mode: "exact" | "minmax", visible: boolean, scaleStale: boolean,
 *   loaded: (Want & {exact: boolean}) | null, pending: Want | null, req: number,
 *   abort: AbortController | null, dragging: boolean, down: {x: number, y: number} | null,
 *   markName: string
 * }} Chart
 */

const GROUP_KINDS = ["joint_position", "joint_velocity", "wrench", "gripper"];
/** @type {Record<string, string>} */
const KIND_LABELS = {
  joint_position: "Joint positions",
  joint_velocity: "Joint velocities",
  wrench: "Force / torque",
  gripper: "Gripper",
  ee_pose: "End-effector pose",
  action: "Action",
};
const PALETTE = [
  "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
  "#e377c2", "#17becf", "#bcbd22", "#393b79", "#637939", "#ad494a",
  "#6b6ecf", "#e7ba52", "#31a354", "#843c39",
];
const MAGNITUDE_COLORS = ["#2b3440", "#8a5a12", "#5a2f8e", "#0f5c4a"];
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
const FETCH_DEBOUNCE_MS = 60;
const PAD_FRACTION = 0.1; // fetched windows reach this fraction of the view beyond each side
const DRAG_PX = 5; // a press that moves less than this is a click (seek), not a range drag
const VALUES_CACHE = 256;
const MEASURE_CAP = 5000;

let instances = 0;
let measures = 0;

/**
 * Episode time (ns) → fractional reference-frame index: binary search in `frameT`, linear
 * interpolation between frames, clamped to the first and last frame outside them.
 * @param {number} t_ns
 * @param {ArrayLike<number>} frameT  episode time of each reference frame, increasing
 * @returns {number}
 */
export function timeToFrame(t_ns, frameT) {
  const n = frameT.length;
  if (n < 2 || !(t_ns > frameT[0])) return 0;
  if (t_ns >= frameT[n - 1]) return n - 1;
  let lo = 0;
  let hi = n - 1; // frameT[lo] < t_ns < frameT[hi]
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (frameT[mid] <= t_ns) lo = mid;
    else hi = mid;
  }
  const dt = frameT[lo + 1] - frameT[lo];
  return dt > 0 ? lo + (t_ns - frameT[lo]) / dt : lo;
}

/**
 * Fractional reference-frame index → episode time (ns), interpolating linearly between frames
 * and clamped to the first and last frame.
 * @param {number} frame
 * @param {ArrayLike<number>} frameT  episode time of each reference frame, increasing
 * @returns {number}
 */
export function frameToTime(frame, frameT) {
  const n = frameT.length;
  if (n === 0) return 0;
  if (!(frame > 0)) return frameT[0];
  if (frame >= n - 1) return frameT[n - 1];
  const i = Math.floor(frame);
  return frameT[i] + (frameT[i + 1] - frameT[i]) * (frame - i);
}

/**
 * `timeToFrame` for a whole increasing array of times: one binary search, then a forward walk.
 * @param {ArrayLike<number>} ts
 * @param {ArrayLike<number>} frameT
 * @returns {Float64Array}
 */
function timesToFrames(ts, frameT) {
  const out = new Float64Array(ts.length);
  const n = frameT.length;
  if (n < 2 || ts.length === 0) return out;
  const last = frameT[n - 1];
  let j = Math.max(0, Math.floor(timeToFrame(ts[0], frameT)));
  for (let i = 0; i < ts.length; i++) {
    const t = ts[i];
    if (!(t > frameT[0])) {
      out[i] = 0;
      continue;
    }
    if (t >= last) {
      out[i] = n - 1;
      continue;
    }
    if (frameT[j] > t) j = Math.floor(timeToFrame(t, frameT)); // not increasing: search again
    while (frameT[j + 1] <= t) j++;
    const dt = frameT[j + 1] - frameT[j];
    out[i] = dt > 0 ? j + (t - frameT[j]) / dt : j;
  }
  return out;
}

/**
 * @param {number | null | undefined} v
 * @returns {string}
 */
function formatValue(v) {
  if (v === null || v === undefined || !Number.isFinite(v)) return "—";
  const a = Math.abs(v);
  if (a !== 0 && (a >= 1e5 || a < 1e-3)) return v.toExponential(2);
  return v.toFixed(a >= 100 ? 1 : a >= 1 ? 3 : 4);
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
 * @param {number} ns
 * @returns {string}
 */
function formatSeconds(ns) {
  return `${(ns / 1e9).toFixed(3)} s`;
}

/**
 * @param {string} hex  "#rrggbb"
 * @param {number} alpha
 * @returns {string}
 */
function withAlpha(hex, alpha) {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255}, ${(n >> 8) & 255}, ${n & 255}, ${alpha})`;
}

/**
 * @template {keyof HTMLElementTagNameMap} K
 * @param {K} tag
 * @param {string} [className]
 * @param {string} [text]
 * @returns {HTMLElementTagNameMap[K]}
 */
function el(tag, className, text) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  if (text !== undefined) node.textContent = text;
  return node;
}

/**
 * @param {number | null | undefined} x
 * @param {number | null | undefined} y
 * @param {number | null | undefined} z
 * @returns {number | null}
 */
function norm3(x, y, z) {
  if (x === null || x === undefined || y === null || y === undefined || z === null || z === undefined) {
    return null;
  }
  return Math.sqrt(x * x + y * y + z * z);
}

/**
 * Channels of a wrench stream: per-axis names like `fx`, `left_fx`, `force_x`, `tz`, `mx`.
 * @param {string} name
 * @returns {{prefix: string, torque: boolean, axis: string} | null}
 */
function wrenchAxis(name) {
  const m = /^(.*?)[_.\s]?(f|t|m|force|torque)[_.]?([xyz])$/i.exec(name);
  if (!m) return null;
  const kind = m[2].toLowerCase();
  return { prefix: m[1], torque: kind !== "f" && kind !== "force", axis: m[3].toLowerCase() };
}

/**
 * Renders the sensor plots of one episode into `root`.
 * @param {HTMLElement} root  an empty container (the page gives it id="plots")
 * @param {{episode: any, alignment: any, onSeek?: (frame: number) => void}} opts
 * @returns {{ setFrame(frame: number): void, resize(): void, destroy(): void }}
 */
export function createPlots(root, opts) {
  const { episode, alignment, onSeek } = opts;
  const instance = ++instances;
  const syncKey = `cairn-plots-${instance}`;

  /** @type {ArrayLike<number>} */
  let frameT = alignment && Array.isArray(alignment.frame_t_ns) ? alignment.frame_t_ns : [];
  if (frameT.length === 0) {
    // No alignment: frames spread evenly over the episode.
    const count = Math.max(1, Number(episode.frame_count) || 1);
    const duration = Number(episode.duration_ns) || 0;
    frameT = Float64Array.from({ length: count }, (_v, k) => (count > 1 ? (duration * k) / (count - 1) : 0));
  }
  const frameCount = frameT.length;
  const maxX = Math.max(1, frameCount - 1);
  const minSpan = Math.min(maxX, 2);
  const episodeId = encodeURIComponent(String(episode.id));

  /** @type {View} */
  let view = { min: 0, max: maxX };
  /** @type {View | null} */
  let queuedView = null;
  let viewRaf = 0;
  let fetchTimer = 0;
  let frame = 0;
  let destroyed = false;
  /** @type {Map<number, FrameValues>} */
  const valuesCache = new Map(); // frame → its values, oldest first
  let valuesWanted = -1;
  let valuesBusy = false;
  /** @type {AbortController | null} */
  let valuesAbort = null;

  /** @type {Chart[]} */
  const charts = [];

  root.classList.add("cairn-plots");
  root.replaceChildren();

  // --- toolbar ---------------------------------------------------------------------------
  const toolbar = el("div", "plots-toolbar");
  toolbar.setAttribute("role", "group");
  toolbar.setAttribute("aria-label", "Plot time range");
  /**
   * @param {string} text
   * @param {string} label
   * @param {() => void} action
   */
  const toolButton = (text, label, action) => {
    const b = el("button", "plots-btn", text);
    b.type = "button";
    b.title = label;
    b.setAttribute("aria-label", label);
    b.addEventListener("click", action);
    toolbar.append(b);
    return b;
  };
  toolButton("−", "Zoom out", () => zoomBy(2));
  toolButton("+", "Zoom in", () => zoomBy(0.5));
  toolButton("Fit", "Show the whole episode", () => setView(0, maxX));
  toolButton("◀", "Pan earlier", () => panBy(-0.5));
  toolButton("▶", "Pan later", () => panBy(0.5));
  const rangeEl = el("span", "plots-range");
  toolbar.append(rangeEl);
  root.append(toolbar);

  const list = el("div", "plots-list");
  root.append(list);

  // --- charts ----------------------------------------------------------------------------
  /** @type {StreamInfo[]} */
  const streams = Array.isArray(episode.streams) ? episode.streams : [];
  /** @type {StreamInfo[]} */
  const ordered = [];
  for (const kind of GROUP_KINDS) ordered.push(...streams.filter((s) => s.kind === kind));
  ordered.push(...streams.filter((s) => !GROUP_KINDS.includes(s.kind)));
  /** @type {Record<string, number>} */
  const perKind = {};
  for (const s of ordered) perKind[s.kind] = (perKind[s.kind] ?? 0) + 1;

  for (const stream of ordered) {
    const label = KIND_LABELS[stream.kind];
    const title = !label ? stream.name : perKind[stream.kind] > 1 ? `${label} — ${stream.name}` : label;
    charts.push(makeChart(stream, title));
  }
  if (charts.length === 0) list.append(el("p", "plots-empty", "This episode has no sensor streams."));

  const io = typeof IntersectionObserver === "function"
    ? new IntersectionObserver((entries) => {
      for (const entry of entries) {
        const chart = charts.find((c) => c.card === entry.target);
        if (chart) setVisible(chart, entry.isIntersecting);
      }
    }, { rootMargin: "200px 0px" })
    : null;
  for (const chart of charts) {
    if (io) io.observe(chart.card);
    else setVisible(chart, true);
  }
  const ro = typeof ResizeObserver === "function" ? new ResizeObserver(() => resize()) : null;
  ro?.observe(root);
  updateRangeLabel();
  setFrame(0);

  /**
   * @param {StreamInfo} stream
   * @param {string} title
   * @returns {Chart}
   */
  function makeChart(stream, title) {
    const names = Array.isArray(stream.channel_names) && stream.channel_names.length > 0
      ? stream.channel_names
      : [];
    const card = el("section", `plot-card kind-${String(stream.kind ?? "other").replace(/[^a-z_]/gi, "")}`);
    card.setAttribute("aria-label", title);
    const head = el("div", "plot-head");
    head.append(el("h3", "plot-title", title));
    const meta = [stream.name];
    if (stream.rate_hz) meta.push(`${Number(stream.rate_hz).toFixed(stream.rate_hz >= 10 ? 0 : 1)} Hz`);
    meta.push(`${names.length} channel${names.length === 1 ? "" : "s"}`);
    head.append(el("span", "plot-meta", meta.join(" · ")));
    const statusEl = el("span", "plot-status", "loading…");
    const sampleEl = el("span", "plot-sample", "");
    head.append(statusEl, sampleEl);
    const plotEl = el("div", "plot-canvas");
    plotEl.setAttribute("role", "img");
    plotEl.setAttribute("aria-label", `${title} over time; the values at the current frame are listed below`);
    const legend = el("div", "plot-legend");
    legend.setAttribute("role", "group");
    legend.setAttribute("aria-label", `Channels of ${title}`);
    card.append(head, plotEl, legend);
    list.append(card);

    // Channels: the stream's own, then a computed |F| per F/T sensor with fx, fy and fz.
    /** @type {Omit<Channel, "toggle" | "value">[]} */
    const specs = [];
    const isWrench = stream.kind === "wrench";
    const axes = names.map((n) => (isWrench ? wrenchAxis(n) : null));
    const hasForce = axes.some((a) => a && !a.torque);
    const hasTorque = axes.some((a) => a && a.torque);
    const twoScales = hasForce && hasTorque;
    names.forEach((name, i) => {
      const ax = axes[i];
      const torque = Boolean(ax && ax.torque);
      specs.push({
        name,
        color: PALETTE[i % PALETTE.length],
        scale: twoScales && torque ? "torque" : "y",
        dash: torque ? [5, 3] : null,
        src: i,
        mag: null,
        on: true,
      });
    });
    if (isWrench) {
      /** @type {Map<string, Record<string, number>>} */
      const sensors = new Map();
      axes.forEach((ax, i) => {
        if (!ax || ax.torque) return;
        const key = ax.prefix.toLowerCase();
        const entry = sensors.get(key) ?? {};
        entry[ax.axis] = i;
        entry.prefixIndex = entry.prefixIndex ?? i;
        sensors.set(key, entry);
      });
      let sensor = 0;
      for (const entry of sensors.values()) {
        if (entry.x === undefined || entry.y === undefined || entry.z === undefined) continue;
        const prefix = axes[entry.prefixIndex]?.prefix ?? "";
        specs.push({
          name: prefix ? `${prefix} |F|` : "|F|",
          color: MAGNITUDE_COLORS[sensor++ % MAGNITUDE_COLORS.length],
          scale: "y",
          dash: null,
          src: -1,
          mag: [entry.x, entry.y, entry.z],
          on: true,
        });
      }
    }

    /** @type {Chart} */
    const chart = /** @type {any} */ ({
      stream, title, card, plotEl, statusEl, sampleEl, channels: [], mode: "exact",
      visible: false, scaleStale: true, loaded: null, pending: null, req: 0, abort: null,
      dragging: false, down: null, markName: `plot-redraw-start:${instance}:${charts.length}`,
    });

    for (const spec of specs) {
      // A toggle button (Enter or Space) per channel; its value sits beside it, outside its name.
      const item = el("span", "plot-chan-item");
      const toggle = el("button", "plot-chan");
      toggle.type = "button";
      toggle.setAttribute("aria-pressed", "true");
      toggle.title = spec.mag
        ? "|F| = √(fx² + fy² + fz²); when downsampled, bounds from the per-axis min/max. Click to show or hide"
        : `Show or hide ${spec.name}`;
      const swatch = el("span", spec.dash ? "plot-swatch is-dashed" : "plot-swatch");
      swatch.style.borderColor = spec.color;
      toggle.append(swatch, el("span", "plot-chan-name", spec.name));
      const value = el("span", "plot-chan-value", "—");
      item.append(toggle, value);
      legend.append(item);
      /** @type {Channel} */
      const channel = { ...spec, toggle, value };
      chart.channels.push(channel);
      toggle.addEventListener("click", () => {
        setChannel(channel, !channel.on);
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

    /** @type {Record<string, unknown>[]} */
    const series = [{}];
    /** @type {{series: [number, number], fill: string}[]} */
    const bands = [];
    chart.channels.forEach((ch, i) => {
      const common = {
        label: ch.name, stroke: ch.color, scale: ch.scale, width: ch.mag ? 1.6 : 1.25,
        points: { show: false }, spanGaps: false,
      };
      series.push({ ...common, dash: ch.dash ?? undefined });
      series.push({ ...common, label: `${ch.name} max`, width: 1, show: false, dash: ch.dash ?? undefined });
      bands.push({ series: [2 + 2 * i, 1 + 2 * i], fill: withAlpha(ch.color, ch.mag ? 0.12 : 0.2) });
    });

    const grid = { stroke: "#e8ecf0", width: 1 };
    const ticks = { stroke: "#d3d9e0", width: 1, size: 4 };
    /** @type {Record<string, unknown>[]} */
    const axesOpts = [
      {
        scale: "x", stroke: "#5d6b78", font: AXIS_FONT, grid, ticks, size: 28, space: 70,
        incrs: FRAME_INCRS,
        values: (/** @type {UPlot} */ _u, /** @type {number[]} */ splits) =>
          splits.map((v) => String(Math.round(v))),
      },
      {
        scale: "y", stroke: "#5d6b78", font: AXIS_FONT, labelFont: AXIS_LABEL_FONT, grid, ticks,
        size: Y_AXIS_SIZE, label: twoScales ? "force" : undefined, labelSize: twoScales ? AXIS_LABEL_SIZE : 0,
        values: tickValues,
      },
    ];
    if (twoScales) {
      axesOpts.push({
        scale: "torque", side: 1, stroke: "#5d6b78", font: AXIS_FONT, labelFont: AXIS_LABEL_FONT,
        grid: { show: false }, ticks, size: RIGHT_AXIS_SIZE, label: "torque", labelSize: AXIS_LABEL_SIZE,
        values: tickValues,
      });
    }
    // Same plot-area insets on every chart, so that one frame is at the same x on all of them.
    const leftInset = twoScales ? 0 : AXIS_LABEL_SIZE;
    const rightInset = twoScales ? 0 : RIGHT_AXIS_SIZE + AXIS_LABEL_SIZE;

    const { width, height } = chartSize(chart);
    const u = new uPlot({
      width,
      height,
      padding: [10, rightInset + RIGHT_PAD, 0, leftInset],
      legend: { show: false },
      select: { show: true },
      scales: {
        x: {
          time: false,
          auto: false,
          range: (/** @type {UPlot} */ _u, /** @type {number|null} */ min, /** @type {number|null} */ max) =>
            clampView(min, max),
        },
        y: { auto: true },
        torque: { auto: true },
      },
      series,
      bands,
      axes: axesOpts,
      cursor: {
        x: true,
        y: false,
        points: { show: false },
        drag: { x: true, y: false, setScale: false, dist: DRAG_PX },
        bind: { dblclick: () => null },
        // Hover position only: zoom is shared by setView, not by uPlot's sync.
        sync: {
          key: syncKey, setSeries: false, scales: ["x", null],
          filters: { pub: (/** @type {string} */ type) => type === "mousemove" },
        },
      },
      hooks: {
        drawClear: [() => performance.mark(chart.markName)],
        draw: [
          (/** @type {UPlot} */ self) => {
            recordRedraw(chart, self);
            if (chart.overlay) placeCursor(chart);
          },
        ],
        setSelect: [(/** @type {UPlot} */ self) => onSelect(chart, self)],
      },
    }, series.map(() => []), plotEl);
    chart.u = u;

    const overlay = el("div", "plot-frame-cursor");
    overlay.hidden = true;
    u.over.append(overlay);
    chart.overlay = overlay;

    u.over.addEventListener("wheel", (e) => onWheel(chart, e), { passive: false });
    u.over.addEventListener("dblclick", () => setView(0, maxX));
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
      if (onSeek) {
        const rect = u.over.getBoundingClientRect();
        const x = u.posToVal(e.clientX - rect.left, "x");
        onSeek(Math.min(frameCount - 1, Math.max(0, Math.round(x))));
      }
    });
    if (!stream.sample_count && stream.sample_count !== undefined) statusEl.textContent = "no samples";
    return chart;
  }

  /**
   * @param {Channel} channel
   * @param {boolean} on
   */
  function setChannel(channel, on) {
    channel.on = on;
    channel.toggle.setAttribute("aria-pressed", String(on));
  }

  /**
   * @param {Chart} chart
   * @returns {{width: number, height: number}}
   */
  function chartSize(chart) {
    const width = Math.floor(chart.plotEl.clientWidth || list.clientWidth || root.clientWidth || 600);
    const fromCss = parseFloat(getComputedStyle(chart.card).getPropertyValue("--plot-height"));
    return { width: Math.max(120, width), height: Number.isFinite(fromCss) && fromCss > 40 ? fromCss : 200 };
  }

  /**
   * The plot area's width in CSS pixels. Every chart has the same fixed insets (see makeChart);
   * uPlot's own bbox leaves out axes that it hides while a chart has no data yet.
   * @param {Chart} chart
   * @returns {number}
   */
  function plotWidth(chart) {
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

  // --- the shared time window ------------------------------------------------------------
  /**
   * Clamps a frame range to the episode, at least `minSpan` wide; null means the whole episode.
   * @param {number | null | undefined} min
   * @param {number | null | undefined} max
   * @returns {[number, number]}
   */
  function clampView(min, max) {
    if (min === null || min === undefined || max === null || max === undefined) return [0, maxX];
    if (!Number.isFinite(min) || !Number.isFinite(max)) return [0, maxX];
    let a = Math.min(min, max);
    let b = Math.max(min, max);
    if (b - a >= maxX) return [0, maxX];
    if (b - a < minSpan) {
      const c = (a + b) / 2;
      a = c - minSpan / 2;
      b = c + minSpan / 2;
    }
    if (a < 0) {
      b -= a;
      a = 0;
    }
    if (b > maxX) {
      a -= b - maxX;
      b = maxX;
    }
    return [Math.max(0, a), b];
  }

  /**
   * Sets the time window of every chart (frames) and schedules the refetch.
   * @param {number} min
   * @param {number} max
   */
  function setView(min, max) {
    if (destroyed) return;
    const [a, b] = clampView(min, max);
    queuedView = null;
    if (a === view.min && b === view.max) return;
    view = { min: a, max: b };
    for (const chart of charts) {
      if (chart.visible) applyScale(chart);
      else chart.scaleStale = true;
    }
    updateRangeLabel();
    scheduleFetch();
  }

  /**
   * Wheel events come faster than frames: apply the latest range once per animation frame.
   * @param {number} min
   * @param {number} max
   */
  function queueView(min, max) {
    const [a, b] = clampView(min, max);
    queuedView = { min: a, max: b };
    if (!viewRaf) {
      viewRaf = requestAnimationFrame(() => {
        viewRaf = 0;
        if (queuedView) setView(queuedView.min, queuedView.max);
      });
    }
  }

  /** @param {Chart} chart */
  function applyScale(chart) {
    chart.scaleStale = false;
    chart.u.setSelect({ left: 0, top: 0, width: 0, height: 0 }, false);
    chart.u.setScale("x", { min: view.min, max: view.max });
  }

  /** @param {number} factor  new span / old span, around the current frame when it is in view */
  function zoomBy(factor) {
    const anchor = frame >= view.min && frame <= view.max ? frame : (view.min + view.max) / 2;
    setView(anchor - (anchor - view.min) * factor, anchor + (view.max - anchor) * factor);
  }

  /** @param {number} fraction  of the view's span; negative pans earlier */
  function panBy(fraction) {
    const shift = (view.max - view.min) * fraction;
    setView(view.min + shift, view.max + shift);
  }

  /**
   * @param {Chart} chart
   * @param {WheelEvent} e
   */
  function onWheel(chart, e) {
    e.preventDefault();
    const rect = chart.u.over.getBoundingClientRect();
    if (rect.width <= 0) return;
    const base = queuedView ?? view;
    const span = base.max - base.min;
    const unit = e.deltaMode === 1 ? 16 : e.deltaMode === 2 ? rect.width : 1;
    let dx = e.deltaX * unit;
    let dy = e.deltaY * unit;
    if (e.shiftKey && dx === 0) {
      dx = dy;
      dy = 0;
    }
    if (Math.abs(dx) > Math.abs(dy)) {
      const shift = (dx / rect.width) * span;
      queueView(base.min + shift, base.max + shift);
    } else if (dy !== 0) {
      const factor = Math.min(2, Math.max(0.5, Math.exp(dy * 0.002)));
      const pos = Math.min(1, Math.max(0, (e.clientX - rect.left) / rect.width));
      const anchor = base.min + pos * span;
      queueView(anchor - (anchor - base.min) * factor, anchor + (base.max - anchor) * factor);
    }
  }

  /**
   * uPlot's drag selection (its own zoom is off): zoom every chart to the selected range.
   * @param {Chart} chart
   * @param {UPlot} u
   */
  function onSelect(chart, u) {
    if (!chart.dragging) return;
    chart.dragging = false;
    const { left, width } = u.select;
    u.setSelect({ left: 0, top: 0, width: 0, height: 0 }, false);
    if (width < DRAG_PX) return;
    setView(u.posToVal(left, "x"), u.posToVal(left + width, "x"));
  }

  function updateRangeLabel() {
    const a = Math.round(view.min);
    const b = Math.round(view.max);
    const t0 = formatSeconds(frameToTime(view.min, frameT));
    const t1 = formatSeconds(frameToTime(view.max, frameT));
    rangeEl.textContent = `Frames ${a}–${b} of ${frameCount} · ${t0} – ${t1}`;
  }

  // --- fetching stream windows -------------------------------------------------------------
  /**
   * @param {Chart} chart
   * @param {boolean} visible
   */
  function setVisible(chart, visible) {
    chart.visible = visible;
    if (!visible || destroyed) return;
    if (chart.scaleStale) applyScale(chart);
    maybeFetch(chart);
  }

  function scheduleFetch() {
    clearTimeout(fetchTimer);
    fetchTimer = window.setTimeout(() => {
      for (const chart of charts) maybeFetch(chart);
    }, FETCH_DEBOUNCE_MS);
  }

  /**
   * Fetches the chart's window for the current view unless what it has (or is fetching) will do.
   * @param {Chart} chart
   */
  function maybeFetch(chart) {
    if (destroyed || !chart.visible || chart.stream.sample_count === 0) return;
    const w = plotWidth(chart);
    if (!(w > 0)) return;
    const span = view.max - view.min;
    const pad = span * PAD_FRACTION;
    const x0 = Math.max(0, view.min - pad);
    const x1 = Math.min(maxX, view.max + pad);
    const points = Math.min(20000, Math.max(4, Math.round((w * (x1 - x0)) / span)));
    const p = chart.pending;
    if (p && p.x0 === x0 && p.x1 === x1 && p.points === points) return;
    const have = chart.loaded;
    if (!p && have && have.x0 <= view.min + 1e-9 && have.x1 >= view.max - 1e-9) {
      if (have.exact) return;
      const inView = (have.points * span) / Math.max(1e-9, have.x1 - have.x0);
      if (inView >= 0.7 * w && inView <= 1.5 * w) return;
    }
    fetchWindow(chart, { x0, x1, points });
  }

  /**
   * @param {Chart} chart
   * @param {Want} want
   */
  async function fetchWindow(chart, want) {
    chart.abort?.abort();
    const abort = new AbortController();
    chart.abort = abort;
    const token = ++chart.req;
    chart.pending = want;
    chart.card.classList.add("is-loading");
    const start = Math.floor(frameToTime(want.x0, frameT));
    const end = Math.ceil(frameToTime(want.x1, frameT));
    const url = `/api/v1/episodes/${episodeId}/streams/${encodeURIComponent(chart.stream.name)}`
      + `?start_ns=${start}&end_ns=${end}&max_points=${want.points}`;
    try {
      const resp = await fetch(url, { signal: abort.signal, headers: { Accept: "application/json" } });
      if (!resp.ok) throw new Error(await errorText(resp));
      /** @type {StreamWindow} */
      const body = await resp.json();
      if (token !== chart.req || destroyed) return;
      showWindow(chart, body, want);
    } catch (err) {
      if (token !== chart.req || destroyed || abort.signal.aborted) return;
      chart.statusEl.textContent = `could not load: ${err instanceof Error ? err.message : String(err)}`;
      chart.card.classList.add("is-error");
    } finally {
      if (token === chart.req) {
        chart.pending = null;
        chart.abort = null;
        chart.card.classList.remove("is-loading");
      }
    }
  }

  /**
   * @param {Response} resp
   * @returns {Promise<string>}
   */
  async function errorText(resp) {
    try {
      const body = await resp.json();
      if (body && body.error && typeof body.error.message === "string") return body.error.message;
    } catch {
      // not JSON
    }
    return `HTTP ${resp.status}`;
  }

  /**
   * @param {Chart} chart
   * @param {StreamWindow} body
   * @param {Want} want
   */
  function showWindow(chart, body, want) {
    const t = Array.isArray(body.t_ns) ? body.t_ns : [];
    const n = t.length;
    const minmax = body.mode === "minmax";
    const respNames = Array.isArray(body.channel_names) ? body.channel_names : [];
    /** @param {number} src */
    const column = (src) => {
      const name = chart.stream.channel_names?.[src];
      const i = name !== undefined && respNames.includes(name) ? respNames.indexOf(name) : src;
      return i;
    };
    /**
     * @param {(number | null)[][] | undefined} cols
     * @param {number} src
     * @returns {ArrayLike<number | null>}
     */
    const pick = (cols, src) => {
      const c = cols?.[column(src)];
      return Array.isArray(c) && c.length === n ? c : new Array(n).fill(null);
    };

    /** @type {AlignedData} */
    const data = [timesToFrames(t, frameT)];
    for (const ch of chart.channels) {
      if (!minmax) {
        const v = ch.mag ? magnitude(ch.mag.map((s) => pick(body.values, s)), n) : pick(body.values, ch.src);
        data.push(v, v);
      } else if (ch.mag) {
        const [lo, hi] = magnitudeBounds(
          ch.mag.map((s) => pick(body.min, s)), ch.mag.map((s) => pick(body.max, s)), n);
        data.push(lo, hi);
      } else {
        data.push(pick(body.min, ch.src), pick(body.max, ch.src));
      }
    }
    chart.mode = minmax ? "minmax" : "exact";
    chart.loaded = { ...want, points: n, exact: !minmax };
    chart.card.classList.remove("is-error");
    chart.card.classList.toggle("is-minmax", minmax);
    chart.u.batch(() => {
      syncShown(chart, false);
      chart.u.setData(data);
    });
    if (n === 0) chart.statusEl.textContent = "no samples in view";
    else if (minmax) chart.statusEl.textContent = `min/max · ${body.bucket_samples ?? "?"} samples per point`;
    else chart.statusEl.textContent = `exact · ${n} samples`;
  }

  /**
   * @param {ArrayLike<number | null>[]} xyz
   * @param {number} n
   * @returns {(number | null)[]}
   */
  function magnitude(xyz, n) {
    const [x, y, z] = xyz;
    const out = new Array(n);
    for (let i = 0; i < n; i++) out[i] = norm3(x[i], y[i], z[i]);
    return out;
  }

  /**
   * Bounds of |F| over each bucket from the per-axis min/max: the largest |F| is at most the
   * norm of the per-axis largest magnitudes, the smallest at least that of the smallest ones.
   * @param {ArrayLike<number | null>[]} mins
   * @param {ArrayLike<number | null>[]} maxs
   * @param {number} n
   * @returns {[(number | null)[], (number | null)[]]}
   */
  function magnitudeBounds(mins, maxs, n) {
    const lo = new Array(n);
    const hi = new Array(n);
    for (let i = 0; i < n; i++) {
      let sLo = 0;
      let sHi = 0;
      let ok = true;
      for (let a = 0; a < 3; a++) {
        const mn = mins[a][i];
        const mx = maxs[a][i];
        if (mn === null || mn === undefined || mx === null || mx === undefined) {
          ok = false;
          break;
        }
        const big = Math.max(Math.abs(mn), Math.abs(mx));
        const small = mn <= 0 && mx >= 0 ? 0 : Math.min(Math.abs(mn), Math.abs(mx));
        sHi += big * big;
        sLo += small * small;
      }
      lo[i] = ok ? Math.sqrt(sLo) : null;
      hi[i] = ok ? Math.sqrt(sHi) : null;
    }
    return [lo, hi];
  }

  /**
   * Shows each channel's series per its toggle: the max series only in min/max mode.
   * @param {Chart} chart
   * @param {boolean} [batch]  wrap in u.batch (false when already inside one)
   */
  function syncShown(chart, batch = true) {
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

  // --- current frame: cursor and readout ---------------------------------------------------
  /** @param {Chart} chart */
  function placeCursor(chart) {
    const u = chart.u;
    const sx = u.scales.x;
    const inside = sx.min !== null && sx.min !== undefined && sx.max !== null && sx.max !== undefined
      && frame >= sx.min && frame <= sx.max;
    if (inside) chart.overlay.style.transform = `translateX(${u.valToPos(frame, "x")}px)`;
    if (chart.overlay.hidden === inside) chart.overlay.hidden = !inside;
  }

  /** @param {number} k */
  function requestValues(k) {
    valuesWanted = k;
    const hit = valuesCache.get(k);
    if (hit) {
      showValues(hit);
      return;
    }
    if (!valuesBusy) loadValues(k);
  }

  /** @param {number} k */
  async function loadValues(k) {
    valuesBusy = true;
    valuesAbort = new AbortController();
    try {
      const resp = await fetch(`/api/v1/episodes/${episodeId}/frames/${k}/values`, {
        signal: valuesAbort.signal, headers: { Accept: "application/json" },
      });
      if (!resp.ok) throw new Error(await errorText(resp));
      /** @type {FrameValues} */
      const body = await resp.json();
      if (destroyed) return;
      valuesCache.set(k, body);
      if (valuesCache.size > VALUES_CACHE) {
        const oldest = valuesCache.keys().next().value;
        if (oldest !== undefined) valuesCache.delete(oldest);
      }
      showValues(body);
    } catch {
      if (destroyed) return;
      if (k === valuesWanted) showValues(null);
    } finally {
      valuesBusy = false;
      valuesAbort = null;
    }
    if (destroyed || valuesWanted === k) return;
    const hit = valuesCache.get(valuesWanted);
    if (hit) showValues(hit);
    else loadValues(valuesWanted);
  }

  /** @param {FrameValues | null} body */
  function showValues(body) {
    for (const chart of charts) {
      const s = body && body.streams ? body.streams[chart.stream.name] : undefined;
      const vals = s && Array.isArray(s.values) ? s.values : null;
      const sampleText = s ? `sample ${s.sample_index} · ${formatSeconds(s.t_ns)}` : "";
      if (chart.sampleEl.textContent !== sampleText) chart.sampleEl.textContent = sampleText;
      for (const ch of chart.channels) {
        let v = null;
        if (vals && ch.mag) v = norm3(vals[ch.mag[0]], vals[ch.mag[1]], vals[ch.mag[2]]);
        else if (vals) v = vals[ch.src] ?? null;
        const text = formatValue(v);
        if (ch.value.textContent !== text) ch.value.textContent = text;
      }
    }
  }

  // --- the public surface ------------------------------------------------------------------
  /** @param {number} k  reference-frame index */
  function setFrame(k) {
    if (destroyed) return;
    const next = Math.min(frameCount - 1, Math.max(0, Math.round(Number(k) || 0)));
    const changed = next !== frame;
    frame = next;
    for (const chart of charts) placeCursor(chart);
    if (changed || valuesWanted < 0) requestValues(frame);
  }

  function resize() {
    if (destroyed) return;
    for (const chart of charts) {
      const { width, height } = chartSize(chart);
      if (chart.plotEl.clientWidth <= 0) continue;
      if (width !== chart.u.width || height !== chart.u.height) {
        chart.u.setSize({ width, height });
        chart.u.setCursor({ left: -10, top: -10 }); // uPlot would rescale a stale hover line
      }
    }
    scheduleFetch();
  }

  function destroy() {
    if (destroyed) return;
    destroyed = true;
    clearTimeout(fetchTimer);
    if (viewRaf) cancelAnimationFrame(viewRaf);
    io?.disconnect();
    ro?.disconnect();
    valuesAbort?.abort();
    for (const chart of charts) {
      chart.abort?.abort();
      chart.u.destroy();
      performance.clearMarks(chart.markName);
    }
    charts.length = 0;
    root.replaceChildren();
    root.classList.remove("cairn-plots");
  }

  return { setFrame, resize, destroy };
}
