// @ts-check
/**
 * The player's timeline: a frame ruler, a row of difference markers, a lane per side (the
 * reconcile page's annotators A and B; every annotation on the episode page: segments and
 * events, per arm when bimanual) and the playhead, on one canvas.
 * A click seeks (on a marker: jumps to that difference), a drag scrubs, Ctrl+wheel zooms
 * (Shift+wheel pans; a plain wheel scrolls the page, as on the annotate page). The window is
 * the store's `views.timeline`, which keeps a sought playhead in view; the marks never change
 * here, so nothing is dragged but the playhead.
 */

import { laneList, zoomAround } from "./diffs.js";
import { wheelIntent, wheelPixels, zoomFactor } from "../annotate/wheel.js";
import { GUTTER, RULER_H, DIFF_H, LANE_H, paintRuler, paintLane, paintMarkers } from "./paint.js";

/** @typedef {import("./diffs.js").Difference} Difference */
/** @typedef {import("./diffs.js").Marks} Marks */

export class Lanes {
  /**
   * @param {HTMLCanvasElement} canvas
   * @param {import("../annotate/store.js").Store} store
   * @param {{names: string[], marks: Marks[], differences: Difference[]}} data  a lane per side
   * @param {(i: number) => void} onJump  a click on difference marker i
   */
  constructor(canvas, store, data, onJump) {
    this.canvas = canvas;
    this.store = store;
    this.data = data;
    this.onJump = onJump;
    this.frames = store.frames;
    this.lanes = laneList(store.protocol.bimanual, data.names);
    /** @type {number | null} the difference last jumped to (highlighted) */
    this.current = null;
    this.width = 800;
    this.height = RULER_H + DIFF_H + LANE_H * this.lanes.length + 4;
    this.scrubbing = false;
    this.pending = false;
    const ctx = canvas.getContext("2d");
    if (!ctx) throw new Error("no 2D canvas");
    this.ctx = ctx;
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", (e) => this.up(e));
    canvas.addEventListener("wheel", (e) => this.wheel(e), { passive: false });
    new ResizeObserver(() => this.resize()).observe(canvas);
    store.subscribe((c) => {
      if (c.frameChanged || c.viewChanged.includes("timeline")) this.request();
    });
    this.resize();
  }

  /** @param {number | null} i  highlights difference i (null: none) */
  highlight(i) {
    this.current = i;
    this.canvas.dataset.current = i === null ? "" : String(i);
    this.request();
  }

  resize() {
    const dpr = window.devicePixelRatio || 1;
    this.width = this.canvas.clientWidth || 800;
    this.canvas.style.height = `${this.height}px`;
    this.canvas.width = Math.round(this.width * dpr);
    this.canvas.height = Math.round(this.height * dpr);
    this.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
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

  get view() {
    return this.store.views.timeline;
  }

  /** @param {number} k  frame (fractional) → x, px */
  x(k) {
    const v = this.view;
    return GUTTER + ((k - v.min) / (v.max - v.min)) * (this.width - GUTTER);
  }

  /** @param {number} x */
  frameAt(x) {
    const v = this.view;
    return v.min + ((x - GUTTER) / Math.max(1, this.width - GUTTER)) * (v.max - v.min);
  }

  /** @param {MouseEvent} e */
  pos(e) {
    const r = this.canvas.getBoundingClientRect();
    return { x: e.clientX - r.left, y: e.clientY - r.top };
  }

  /** The difference whose marker is under (x, y), or -1. @param {number} x @param {number} y */
  markerAt(x, y) {
    if (y < RULER_H || y >= RULER_H + DIFF_H) return -1;
    let best = -1;
    let bestD = 8;
    this.data.differences.forEach((d, i) => {
      const dx = Math.abs(this.x(d.frame + 0.5) - x);
      if (dx < bestD) [best, bestD] = [i, dx];
    });
    return best;
  }

  /** @param {PointerEvent} e */
  down(e) {
    const { x, y } = this.pos(e);
    const hit = this.markerAt(x, y);
    if (hit >= 0) return this.onJump(hit);
    if (x < GUTTER) return;
    this.canvas.setPointerCapture(e.pointerId);
    this.scrubbing = true;
    this.store.dispatch({ type: "seek", frame: this.frameAt(x) });
  }

  /** @param {PointerEvent} e */
  move(e) {
    const { x, y } = this.pos(e);
    if (!this.scrubbing) {
      this.canvas.style.cursor = this.markerAt(x, y) >= 0 ? "pointer" : x < GUTTER ? "default" : "col-resize";
      return;
    }
    this.store.dispatch({ type: "seek", frame: this.frameAt(Math.max(GUTTER, x)) });
  }

  /** @param {PointerEvent} e */
  up(e) {
    if (this.canvas.hasPointerCapture(e.pointerId)) this.canvas.releasePointerCapture(e.pointerId);
    this.scrubbing = false;
  }

  /** @param {WheelEvent} e  the annotate page's rule (`wheel.js`): Ctrl+wheel zooms, Shift or
   * a sideways wheel pans, a plain wheel scrolls the page */
  wheel(e) {
    const intent = wheelIntent(e);
    if (!intent) return;
    e.preventDefault();
    const v = this.view;
    const span = v.max - v.min;
    const { dx, dy } = wheelPixels(e, this.width);
    let next;
    if (intent === "pan") {
      const shift = (dx / Math.max(1, this.width - GUTTER)) * span;
      const min = Math.max(0, Math.min(this.frames - span, v.min + shift));
      next = { min, max: min + span };
    } else {
      next = zoomAround(v, zoomFactor(dy), this.frameAt(this.pos(e).x), this.frames);
    }
    this.store.dispatch({ type: "setView", window: "timeline", min: next.min, max: next.max });
  }

  /** Zooms out to the whole episode. */
  fit() {
    this.store.dispatch({ type: "setView", window: "timeline", min: 0, max: this.frames });
  }

  draw() {
    const { ctx, width: w, height: h } = this;
    ctx.clearRect(0, 0, w, h);
    ctx.fillStyle = "#f4f6f8";
    ctx.fillRect(0, 0, w, h);
    ctx.font = "11px system-ui, sans-serif";
    const g = { width: w, view: this.view, x: (/** @type {number} */ k) => this.x(k) };
    const diffs = this.data.differences;
    const cur = this.current === null ? null : diffs[this.current];
    paintRuler(ctx, g);
    const phases = this.store.protocol.phases;
    this.lanes.forEach((lane, i) => {
      paintLane(ctx, g, { lane, marks: this.data.marks[lane.side], diffs, phases }, RULER_H + DIFF_H + i * LANE_H, cur);
    });
    paintMarkers(ctx, g, diffs, cur);
    // Playhead: the current frame's cell, a line through every lane, and its number.
    const k = this.store.frame;
    const px = this.x(k);
    if (px >= GUTTER - 1) {
      ctx.fillStyle = "rgba(214, 39, 40, 0.16)";
      ctx.fillRect(px, RULER_H, Math.max(2, this.x(k + 1) - px), h - RULER_H);
      ctx.fillStyle = "#d62728";
      ctx.fillRect(px, 0, 2, h);
      ctx.fillText(String(k), px + 4, 12);
    }
    this.canvas.dataset.frame = String(k);
  }
}
