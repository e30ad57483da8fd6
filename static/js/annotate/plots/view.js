// @ts-check
/**
 * The plots' time window (`store.views.plots`, in fractional reference frames) and the inputs
 * that move it: zoom around a frame, pan by a fraction, the wheel (which wheel events are the
 * plots', Ctrl+wheel to zoom: `../wheel.js`). Pure functions; the plots dispatch what they return.
 */

import { frameToTime } from "../frametime.js";
import { wheelPixels } from "../wheel.js";

/**
 * @typedef {import("../store.js").Window} Window
 * @typedef {{maxX: number, minSpan: number}} Limits  the last frame, and the narrowest window
 */

/**
 * Clamps a frame range to the episode, at least `minSpan` wide (widened around its middle),
 * shifted inside [0, maxX]; null or non-finite ends mean the whole episode.
 * @param {number | null | undefined} min
 * @param {number | null | undefined} max
 * @param {Limits} limits
 * @returns {[number, number]}
 */
export function clampView(min, max, { maxX, minSpan }) {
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
 * The window scaled by `factor` around `anchor`: the current frame when it is in view, else the
 * window's middle. Not yet clamped.
 * @param {Window} view
 * @param {number} factor  new span / old span
 * @param {number} frame  the playhead
 * @returns {Window}
 */
export function zoomView(view, factor, frame) {
  const anchor = frame >= view.min && frame <= view.max ? frame : (view.min + view.max) / 2;
  return { min: anchor - (anchor - view.min) * factor, max: anchor + (view.max - anchor) * factor };
}

/**
 * The window moved by `fraction` of its span (negative: earlier). Not yet clamped.
 * @param {Window} view
 * @param {number} fraction
 * @returns {Window}
 */
export function panView(view, fraction) {
  const shift = (view.max - view.min) * fraction;
  return { min: view.min + shift, max: view.max + shift };
}

/**
 * The window after one wheel event over a plot `width` pixels wide, with the pointer at
 * `pos` (0…1 across it): a sideways (or Shift+) wheel pans, an upright one zooms around the
 * pointer, at most 2× per event. Null when the event moves nothing. Not yet clamped. Which
 * wheel events reach this (Ctrl+wheel, sideways, Shift+) is `wheelIntent`'s call.
 * @param {Window} base
 * @param {{deltaX: number, deltaY: number, deltaMode: number, shiftKey: boolean}} e
 * @param {number} pos
 * @param {number} width
 * @returns {Window | null}
 */
export function wheelView(base, e, pos, width) {
  const span = base.max - base.min;
  const { dx, dy } = wheelPixels(e, width);
  if (Math.abs(dx) > Math.abs(dy)) {
    const shift = (dx / width) * span;
    return { min: base.min + shift, max: base.max + shift };
  }
  if (dy === 0) return null;
  const factor = Math.min(2, Math.max(0.5, Math.exp(dy * 0.002)));
  const anchor = base.min + Math.min(1, Math.max(0, pos)) * span;
  return { min: anchor - (anchor - base.min) * factor, max: anchor + (base.max - anchor) * factor };
}

/**
 * @param {number} ns
 * @returns {string}
 */
export function formatSeconds(ns) {
  return `${(ns / 1e9).toFixed(3)} s`;
}

/**
 * The toolbar's description of the window: frames and episode times.
 * @param {Window} view
 * @param {ArrayLike<number>} frameT
 */
export function rangeLabel(view, frameT) {
  const t0 = formatSeconds(frameToTime(view.min, frameT));
  const t1 = formatSeconds(frameToTime(view.max, frameT));
  return `Frames ${Math.round(view.min)}–${Math.round(view.max)} of ${frameT.length} · ${t0} – ${t1}`;
}
