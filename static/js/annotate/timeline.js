// @ts-check
/**
 * The timeline: filmstrip thumbnails, a frame ruler, segment lanes (one per arm for bimanual
 * protocols), event markers and the playhead, on one canvas. Ctrl+wheel (or a pinch) zooms from
 * the whole episode down to single frames, Shift+wheel or a sideways wheel pans (`wheel.js`); a
 * plain wheel is left to the page, which scrolls. Dragging a boundary or a marker moves it with
 * frame snapping; a click or drag elsewhere scrubs. The visible window is the store's
 * `views.timeline`: this module computes a new window from the wheel (`zoomWindow`,
 * `panWindow`) and dispatches it; it keeps no state of its own beyond the drag in progress and
 * the thumbnail cache.
 */

import { fetchFrames } from "./api.js";
import { wheelIntent, wheelPixels, zoomFactor } from "./wheel.js";
import { drawSuggestions } from "./suggest.js";

const PALETTE = ["#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#76b7b2", "#edc948", "#b07aa1", "#ff9da7", "#9c755f"];
const THUMB_H = 44;
const RULER_H = 18;
const LANE_H = 28;
const EVENTS_H = 24;

/** The narrowest timeline window, in frames. */
const MIN_SPAN = 8;

/**
 * The timeline window zoomed by `factor` around frame `at` (the frame under the pointer stays
 * under it), between `MIN_SPAN` frames and the whole episode, inside the episode.
 * @param {import("./store.js").Window} view
 * @param {number} factor  new span / old span
 * @param {number} at
 * @param {number} frames
 * @returns {import("./store.js").Window}
 */
export function zoomWindow(view, factor, at, frames) {
  const span = Math.max(MIN_SPAN, Math.min(frames, (view.max - view.min) * factor));
  const frac = (at - view.min) / (view.max - view.min);
  const min = Math.max(0, Math.min(frames - span, at - frac * span));
  return { min, max: min + span };
}

/**
 * The timeline window moved by `shift` frames, inside the episode.
 * @param {import("./store.js").Window} view
 * @param {number} shift
 * @param {number} frames
 * @returns {import("./store.js").Window}
 */
export function panWindow(view, shift, frames) {
  const span = view.max - view.min;
  const min = Math.max(0, Math.min(frames - span, view.min + shift));
  return { min, max: min + span };
}

/**
 * The timeline window after one wheel event (`wheel.js` says which are ours), or null for a
 * wheel the page should have: Ctrl+wheel zooms around frame `at`, a sideways or Shift+wheel
 * pans by the pixels it scrolled over a canvas `width` px wide.
 * @param {import("./store.js").Window} view
 * @param {import("./wheel.js").WheelLike} e
 * @param {number} at  the frame under the pointer
 * @param {number} width
 * @param {number} frames
 * @returns {import("./store.js").Window | null}
 */
export function wheelWindow(view, e, at, width, frames) {
  const intent = wheelIntent(e);
  if (!intent) return null;
  const { dx, dy } = wheelPixels(e, width);
  if (intent === "pan") return panWindow(view, (dx / Math.max(1, width)) * (view.max - view.min), frames);
  return zoomWindow(view, zoomFactor(dy), at, frames);
}

/**
 * Which thumbnails the filmstrip of view [v0, v1) needs at `width` px: every `step`-th frame
 * from `first`, `count` of them, enough to reach the view's end (or the episode's). One
 * thumbnail per ~64 px; the count follows from the step, so a step rounded down still covers
 * the whole view (it used to fetch one per 64 px and leave the right end of short episodes
 * empty).
 * @param {number} v0
 * @param {number} v1
 * @param {number} frames
 * @param {number} width
 */
export function thumbPlan(v0, v1, frames, width) {
  const want = Math.max(1, Math.floor(width / 64));
  const step = Math.max(1, Math.floor((v1 - v0) / want));
  const first = Math.max(0, Math.floor(v0 / step) * step);
  const end = Math.min(frames, v1 + step);
  const count = Math.min(1024, Math.max(1, Math.ceil((end - first) / step)));
  return { first, step, count };
}

/** @type {Record<string, string>} */
const SHORT_EVENT = { first_contact: "C", stable_grasp: "G", release: "R" };

/**
 * The event labels that fit on one row without overlapping: each event (in frame order) gets
 * its full label right of its marker, else a short one ("C 27", its key), else none (its marker and the
 * side list still show it).
 * @param {ReadonlyArray<{type: string, frame: number, arm: string | null}>} events  in frame order
 * @param {(frame: number) => number} xOf  the marker's x
 * @param {(text: string) => number} measure  a label's width, px
 * @returns {(string | null)[]}  per event, the label drawn
 */
export function eventLabels(events, xOf, measure) {
  let free = -Infinity;
  return events.map((ev) => {
    const x = xOf(ev.frame) + 8;
    const arm = ev.arm ? " " + ev.arm[0] : "";
    const full = `${ev.type.replace("_", " ")} ${ev.frame}${arm}`;
    // The short label is the event's key (C, G, R), which the annotator already knows.
    const key = SHORT_EVENT[ev.type] ?? ev.type[0].toUpperCase();
    const short = `${key} ${ev.frame}${arm}`;
    const next = xOf(events[events.indexOf(ev) + 1]?.frame ?? Infinity) - 6;
    for (const text of [full, short]) {
      if (x >= free && x + measure(text) <= next) {
        free = x + measure(text) + 4;
        return text;
      }
    }
    return null;
  });
}

export class Timeline {
  /**
   * @param {HTMLCanvasElement} canvas
   * @param {import("./store.js").Store} store
   * @param {any} episode
   */
  constructor(canvas, store, episode) {
    this.canvas = canvas;
    this.store = store;
    this.episode = episode;
    this.frames = store.frames;
    this.lanes = store.protocol.bimanual ? ["left", "right"] : [null];
    /** @type {Map<number, ImageBitmap>} */
    this.thumbs = new Map();
    /** The episode checks' findings, drawn as orange spans under the ruler (`setFlags`).
     * @type {{start_frame: number, end_frame: number, severity: string}[]} */
    this.flags = [];
    /** The detectors' suggestions, drawn as dashed ghosts (`setSuggestions`, suggest.js).
     * @type {import("./suggest.js").Suggestion[]} */
    this.suggestions = [];
    /** @type {Set<string>} */
    this.thumbRequests = new Set();
    /** @type {null | {kind: "scrub"}
     *   | {kind: "boundary", seg: Readonly<import("./doc.js").Segment>, edge: "start" | "end", moved: boolean}
     *   | {kind: "event", ev: Readonly<import("./doc.js").MarkEvent>, moved: boolean}} */
    this.drag = null;
    this.pending = false;
    const ctx = canvas.getContext("2d");
    if (!ctx) throw new Error("no 2D canvas");
    this.ctx = ctx;
    this.height = THUMB_H + RULER_H + LANE_H * this.lanes.length + EVENTS_H + 6;
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", (e) => this.up(e));
    canvas.addEventListener("wheel", (e) => this.wheel(e), { passive: false });
    new ResizeObserver(() => this.resize()).observe(canvas);
    store.subscribe((c) => {
      if (c.frameChanged || c.docChanged || c.armChanged || c.viewChanged.includes("timeline")) this.request();
    });
    this.resize();
  }

  resize() {
    const dpr = window.devicePixelRatio || 1;
    const w = this.canvas.clientWidth || 800;
    this.canvas.style.height = `${this.height}px`;
    this.canvas.width = Math.round(w * dpr);
    this.canvas.height = Math.round(this.height * dpr);
    this.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    this.width = w;
    this.request();
  }

  /** @param {{start_frame: number, end_frame: number, severity: string}[]} flags */
  setFlags(flags) {
    this.flags = flags;
    this.request();
  }

  /** @param {import("./suggest.js").Suggestion[]} list */
  setSuggestions(list) {
    this.suggestions = list;
    this.request();
  }

  request() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      this.draw();
    });
  }

  /** The first visible frame (fractional). */
  get v0() {
    return this.store.views.timeline.min;
  }

  /** The end of the visible range (fractional, exclusive). */
  get v1() {
    return this.store.views.timeline.max;
  }

  /** @param {number} k */
  x(k) {
    return ((k - this.v0) / (this.v1 - this.v0)) * (this.width ?? 1);
  }

  /** @param {number} x */
  frameAt(x) {
    return this.v0 + (x / (this.width ?? 1)) * (this.v1 - this.v0);
  }

  /** @param {import("./store.js").Window} w */
  show(w) {
    this.store.dispatch({ type: "setView", window: "timeline", min: w.min, max: w.max });
  }

  /** Zooms to the whole episode. */
  fit() {
    this.show({ min: 0, max: this.frames });
  }

  /** @param {number} i */
  laneTop(i) {
    return THUMB_H + RULER_H + i * LANE_H;
  }

  eventsTop() {
    return THUMB_H + RULER_H + this.lanes.length * LANE_H;
  }

  /** @param {PointerEvent} e */
  down(e) {
    const { x, y } = this.pos(e);
    this.canvas.setPointerCapture(e.pointerId);
    const hit = this.hit(x, y);
    this.drag = hit ?? { kind: "scrub" };
    if (!hit) this.store.dispatch({ type: "seek", frame: this.frameAt(x) });
  }

  /** @param {PointerEvent} e */
  move(e) {
    const { x, y } = this.pos(e);
    if (!this.drag) {
      this.canvas.style.cursor = this.hit(x, y) ? "ew-resize" : "pointer";
      return;
    }
    const k = this.frameAt(x);
    const d = this.drag;
    if (d.kind === "scrub") this.store.dispatch({ type: "seek", frame: k });
    else if (d.kind === "boundary") {
      this.store.dispatch({ type: "moveBoundary", segment: d.seg, edge: d.edge, frame: k, record: !d.moved });
      d.moved = true;
    } else {
      this.store.dispatch({ type: "moveEvent", event: d.ev, frame: k, record: !d.moved });
      d.moved = true;
    }
  }

  /** @param {PointerEvent} e */
  up(e) {
    this.canvas.releasePointerCapture(e.pointerId);
    this.drag = null;
  }

  /** @param {WheelEvent} e */
  wheel(e) {
    const next = wheelWindow(this.store.views.timeline, e, this.frameAt(this.pos(e).x), this.width ?? 1, this.frames);
    if (!next) return; // a plain wheel: the page scrolls
    e.preventDefault();
    this.show(next);
  }

  /** @param {MouseEvent} e */
  pos(e) {
    const r = this.canvas.getBoundingClientRect();
    return { x: e.clientX - r.left, y: e.clientY - r.top };
  }

  /**
   * What is under the pointer: a segment boundary or an event marker.
   * @param {number} x
   * @param {number} y
   */
  hit(x, y) {
    const et = this.eventsTop();
    if (y >= et && y < et + EVENTS_H) {
      const ev = this.store.doc.events.find((ev) => Math.abs(this.x(ev.frame + 0.5) - x) < 7);
      if (ev) return /** @type {const} */ ({ kind: "event", ev, moved: false });
    }
    for (let i = 0; i < this.lanes.length; i++) {
      const top = this.laneTop(i);
      if (y < top || y >= top + LANE_H) continue;
      for (const seg of this.store.doc.segments.filter((s) => s.arm === this.lanes[i])) {
        if (Math.abs(this.x(seg.start_frame) - x) < 5) return /** @type {const} */ ({ kind: "boundary", seg, edge: "start", moved: false });
        if (Math.abs(this.x(seg.end_frame) - x) < 5) return /** @type {const} */ ({ kind: "boundary", seg, edge: "end", moved: false });
      }
    }
    return null;
  }

  /** Loads the filmstrip thumbnails the current view needs. */
  loadThumbs() {
    const { first, step, count } = thumbPlan(this.v0, this.v1, this.frames, this.width ?? 800);
    const key = `${first}/${step}`;
    if (this.thumbRequests.has(key)) return step;
    const needed = [];
    for (let k = first; k < Math.min(this.frames, this.v1 + step); k += step) if (!this.thumbs.has(k)) needed.push(k);
    if (needed.length === 0) return step;
    this.thumbRequests.add(key);
    const camera = this.episode.reference_camera;
    fetchFrames(this.episode.id, camera, first, count, "thumbnails", step)
      .then((blobs) => Promise.all(blobs.map((b) => createImageBitmap(b))))
      .then((bms) => {
        bms.forEach((bm, i) => this.thumbs.set(first + i * step, bm));
        this.request();
      })
      .catch(() => this.thumbRequests.delete(key));
    return step;
  }

  draw() {
    const ctx = this.ctx;
    const w = this.width ?? 800;
    ctx.clearRect(0, 0, w, this.height);
    ctx.fillStyle = "#f4f6f8";
    ctx.fillRect(0, 0, w, this.height);
    ctx.font = "11px system-ui, sans-serif";
    // Filmstrip.
    const step = this.loadThumbs();
    const ref = this.episode.cameras.find((/** @type {any} */ c) => c.name === this.episode.reference_camera);
    const bgr = ref?.color_order === "bgr";
    for (let k = Math.floor(this.v0 / step) * step; k < this.v1; k += step) {
      const bm = this.thumbs.get(k);
      if (!bm) continue;
      const x0 = this.x(k);
      const tw = Math.max(8, this.x(k + step) - x0 - 1);
      const th = THUMB_H - 4;
      ctx.drawImage(bm, x0, 2, Math.min(tw, (bm.width * th) / bm.height), th);
    }
    void bgr; // thumbnails are colour-corrected at ingest
    // Ruler.
    const rt = THUMB_H;
    ctx.fillStyle = "#e3e8ed";
    ctx.fillRect(0, rt, w, RULER_H);
    const pxPerFrame = w / (this.v1 - this.v0);
    let tick = 1;
    for (const t of [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000]) {
      tick = t;
      if (t * pxPerFrame >= 60) break;
    }
    ctx.fillStyle = "#445";
    ctx.strokeStyle = "#99a";
    for (let k = Math.ceil(this.v0 / tick) * tick; k < this.v1; k += tick) {
      const x = this.x(k);
      ctx.beginPath();
      ctx.moveTo(x + 0.5, rt + RULER_H - 6);
      ctx.lineTo(x + 0.5, rt + RULER_H);
      ctx.stroke();
      ctx.fillText(String(k), x + 3, rt + 12);
    }
    if (pxPerFrame >= 6) {
      // Single frames: a cell per frame.
      ctx.strokeStyle = "#ccd";
      for (let k = Math.floor(this.v0); k < this.v1; k++) {
        const x = this.x(k);
        ctx.beginPath();
        ctx.moveTo(x + 0.5, rt + RULER_H - 3);
        ctx.lineTo(x + 0.5, rt + RULER_H);
        ctx.stroke();
      }
    }
    // The checks' findings: a span under the ruler per flag (red for an exclusion).
    for (const f of this.flags) {
      const x0 = this.x(f.start_frame);
      const x1 = this.x(f.end_frame + 1);
      if (x1 < 0 || x0 > w) continue;
      ctx.fillStyle = f.severity === "exclude" ? "#c0392b" : f.severity === "warn" ? "#e07b00" : "#c9a227";
      ctx.fillRect(x0, rt + RULER_H - 4, Math.max(3, x1 - x0), 4);
    }
    // Lanes.
    const phases = this.store.protocol.phases;
    this.lanes.forEach((arm, i) => {
      const top = this.laneTop(i);
      ctx.fillStyle = arm === this.store.arm ? "#fff" : "#eef1f4";
      ctx.fillRect(0, top + 1, w, LANE_H - 2);
      for (const seg of this.store.doc.segments.filter((s) => s.arm === arm)) {
        const x0 = this.x(seg.start_frame);
        const x1 = this.x(seg.end_frame);
        if (x1 < 0 || x0 > w) continue;
        ctx.fillStyle = PALETTE[Math.max(0, phases.indexOf(seg.phase)) % PALETTE.length];
        ctx.fillRect(x0, top + 3, Math.max(1, x1 - x0), LANE_H - 6);
        ctx.fillStyle = "#1b1f24";
        ctx.fillRect(x0, top + 1, 2, LANE_H - 2);
        ctx.fillStyle = "#fff";
        const text = `${seg.phase} ${seg.start_frame}–${seg.end_frame}`;
        if (x1 - x0 > ctx.measureText(text).width + 8) ctx.fillText(text, Math.max(x0, 0) + 5, top + LANE_H / 2 + 4);
      }
      if (arm) {
        ctx.fillStyle = "#667";
        ctx.fillText(arm, 4, top + 11);
      }
    });
    // Events.
    const et = this.eventsTop();
    const evs = this.store.doc.events;
    const labels = eventLabels(evs, (f) => this.x(f + 0.5), (t) => ctx.measureText(t).width);
    for (const [i, ev] of evs.entries()) {
      const x = this.x(ev.frame + 0.5);
      if (x < -10 || x > w + 10) continue;
      ctx.fillStyle = ev.type === "first_contact" ? "#d62728" : ev.type === "stable_grasp" ? "#2ca02c" : "#1f77b4";
      ctx.beginPath();
      ctx.moveTo(x, et + 2);
      ctx.lineTo(x - 6, et + 12);
      ctx.lineTo(x + 6, et + 12);
      ctx.closePath();
      ctx.fill();
      ctx.fillStyle = "#223";
      const label = labels[i];
      if (label) ctx.fillText(label, x + 8, et + 12);
    }
    // The detectors' suggestions, over the marks (dashed: not marks until accepted).
    if (this.suggestions.length) {
      drawSuggestions(ctx, this.suggestions, this.store.doc, {
        x: (k) => this.x(k), width: w, lanes: this.lanes, laneTop: (i) => this.laneTop(i),
        laneH: LANE_H, eventsTop: et, eventsH: EVENTS_H,
      });
    }
    // Playhead: the cell of the current frame, and its number.
    const k = this.store.frame;
    const px0 = this.x(k);
    const px1 = this.x(k + 1);
    ctx.fillStyle = "rgba(214, 39, 40, 0.18)";
    ctx.fillRect(px0, THUMB_H, Math.max(2, px1 - px0), this.height - THUMB_H);
    ctx.fillStyle = "#d62728";
    ctx.fillRect(px0, 0, 2, this.height);
    ctx.fillText(String(k), px0 + 4, this.height - 4);
  }
}
