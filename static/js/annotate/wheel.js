// @ts-check
/**
 * What a wheel event over the timeline or a plot asks for, the same rule for both: Ctrl+wheel
 * (Cmd+wheel, and a trackpad pinch, which browsers send as a wheel event with `ctrlKey`)
 * zooms; a sideways wheel or swipe, or Shift+wheel (a mouse's sideways scroll) pans; a plain
 * upright wheel is the page's, so it scrolls the page or the plot stack like anywhere else
 * (the wheel used to zoom, and the plots below the timeline could not be scrolled to over it).
 */

/**
 * @typedef {{deltaX: number, deltaY: number, deltaMode: number, ctrlKey: boolean, metaKey?: boolean,
 *   shiftKey: boolean}} WheelLike
 */

/**
 * "zoom", "pan", or null when the event is not ours (leave it to the browser: no preventDefault).
 * @param {WheelLike} e
 * @returns {"zoom" | "pan" | null}
 */
export function wheelIntent(e) {
  if (e.deltaX === 0 && e.deltaY === 0) return null;
  if (e.shiftKey || Math.abs(e.deltaX) > Math.abs(e.deltaY)) return "pan";
  if (e.ctrlKey || e.metaKey) return "zoom";
  return null;
}

/**
 * The wheel's deltas in CSS pixels (lines are 16 px, pages `page` px), with Shift's upright
 * wheel read as sideways.
 * @param {Pick<WheelLike, "deltaX" | "deltaY" | "deltaMode" | "shiftKey">} e
 * @param {number} page  the width of the thing scrolled, for page-mode deltas
 * @returns {{dx: number, dy: number}}
 */
export function wheelPixels(e, page) {
  const unit = e.deltaMode === 1 ? 16 : e.deltaMode === 2 ? page : 1;
  let dx = e.deltaX * unit;
  let dy = e.deltaY * unit;
  if (e.shiftKey && dx === 0) {
    dx = dy;
    dy = 0;
  }
  return { dx, dy };
}

/**
 * The zoom factor (new span / old span) for an upright delta of `dy` px: a mouse notch
 * (~100 px) is about 1.25×, a pinch's small steps zoom smoothly, at most 2× per event.
 * @param {number} dy
 */
export function zoomFactor(dy) {
  return Math.min(2, Math.max(0.5, Math.exp(dy * 0.0022)));
}
