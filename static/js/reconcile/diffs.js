// @ts-check
/**
 * The reconcile player's pure logic: which difference the next / previous key goes to, the
 * frames a difference spans, the lanes to draw, the frame ruler's ticks, the event labels that
 * fit, and the lanes' zoom.
 * The difference list itself comes from the server (`server/src/domain/differences.rs`), in
 * frame order: the page computes nothing about tolerances, so the markers and the list always
 * say what the server's matching says. No DOM here; `tests/unit/reconcile.test.mjs` tests it.
 */

/**
 * @typedef {{kind: "boundary" | "event" | "phase", field: "segments" | "events", arm: string | null,
 *   frame: number, a: number | null, b: number | null, what: string, detail: string}} Difference
 *   as the server sends it; for a phase difference `a` is its first frame and `b` its end (exclusive)
 * @typedef {{phase: string, start_frame: number, end_frame: number, arm: string | null}} Segment
 * @typedef {{type: string, frame: number, arm: string | null}} MarkEvent
 * @typedef {{segments: Segment[], events: MarkEvent[]}} Marks
 * @typedef {{side: number, arm: string | null, label: string}} Lane  `side` indexes the marks
 *   (0 is A, 1 is B: a difference's `a` and `b` frames are theirs)
 * @typedef {{min: number, max: number}} Window
 */

/**
 * The difference the next-difference key goes to from the playhead at `frame`: the one after
 * `current` when the playhead still stands on it (several differences can share a frame, and
 * each gets its turn), else the first one after the playhead. Null when there is none.
 * @param {readonly Difference[]} diffs  in frame order
 * @param {number} frame
 * @param {number | null} current  the difference last jumped to
 * @returns {number | null}
 */
export function nextDiff(diffs, frame, current) {
  if (current !== null && diffs[current]?.frame === frame) return current + 1 < diffs.length ? current + 1 : null;
  const i = diffs.findIndex((d) => d.frame > frame);
  return i < 0 ? null : i;
}

/**
 * The difference the previous-difference key goes to (the mirror of `nextDiff`).
 * @param {readonly Difference[]} diffs  in frame order
 * @param {number} frame
 * @param {number | null} current
 * @returns {number | null}
 */
export function prevDiff(diffs, frame, current) {
  if (current !== null && diffs[current]?.frame === frame) return current > 0 ? current - 1 : null;
  for (let i = diffs.length - 1; i >= 0; i--) if (diffs[i].frame < frame) return i;
  return null;
}

/**
 * The frames a difference covers, [lo, hi) : both sides' marks of a boundary or an event (the
 * frame of each, so the highlight joins them), the stretch of a phase difference.
 * @param {Difference} d
 * @returns {[number, number]}
 */
export function diffSpan(d) {
  if (d.kind === "phase") return [d.a ?? d.frame, d.b ?? d.frame + 1];
  const marks = [d.a, d.b].filter((/** @type {number | null} */ f) => f !== null).map(Number);
  return [Math.min(d.frame, ...marks), Math.max(d.frame, ...marks) + 1];
}

/**
 * The lanes: one per side (A above B, then C, …; the episode page shows every annotation),
 * arm by arm for a bimanual protocol, so that the sides' marks of one arm are next to each
 * other.
 * @param {boolean} bimanual
 * @param {readonly string[]} names
 * @returns {Lane[]}
 */
export function laneList(bimanual, names) {
  /** @type {Lane[]} */
  const out = [];
  for (const arm of bimanual ? ["left", "right"] : [null]) {
    names.forEach((name, side) => {
      out.push({ side, arm, label: `${String.fromCharCode(65 + side)} ${name}${arm ? ` · ${arm}` : ""}` });
    });
  }
  return out;
}

/**
 * The ruler's labelled ticks over the window [v0, v1) drawn `width` px wide: frame numbers a
 * round step apart, at least `minPx` px apart.
 * @param {number} v0
 * @param {number} v1
 * @param {number} width
 * @param {number} [minPx]
 * @returns {{step: number, ticks: number[]}}
 */
export function rulerTicks(v0, v1, width, minPx = 56) {
  const pxPerFrame = width / Math.max(1e-9, v1 - v0);
  let step = 1;
  for (const s of [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000, 50000]) {
    step = s;
    if (s * pxPerFrame >= minPx) break;
  }
  const ticks = [];
  for (let k = Math.ceil(v0 / step) * step; k < v1; k += step) ticks.push(k);
  return { step, ticks };
}

/**
 * The labels of one lane's event markers that fit without overlapping each other or the next
 * marker: each, in x order, gets its full label right of its marker, else its short one, else
 * none (the marker, its title in the list and the form still say what it is).
 * @param {ReadonlyArray<{x: number, full: string, short: string}>} marks  in x order
 * @param {(text: string) => number} measure  a label's width, px
 * @returns {(string | null)[]}
 */
export function fitLabels(marks, measure) {
  let free = -Infinity;
  return marks.map((m, i) => {
    const x = m.x + 7;
    const next = (marks[i + 1]?.x ?? Infinity) - 6;
    for (const text of [m.full, m.short]) {
      if (x >= free && x + measure(text) <= next) {
        free = x + measure(text) + 4;
        return text;
      }
    }
    return null;
  });
}

/**
 * The lanes' window zoomed by `factor` around frame `at` (which stays under the pointer),
 * between 8 frames and the whole episode.
 * @param {Window} view
 * @param {number} factor  new span / old span
 * @param {number} at
 * @param {number} frames
 * @returns {Window}
 */
export function zoomAround(view, factor, at, frames) {
  const span = Math.max(Math.min(8, frames), Math.min(frames, (view.max - view.min) * factor));
  const frac = (at - view.min) / (view.max - view.min);
  const min = Math.max(0, Math.min(frames - span, at - frac * span));
  return { min, max: min + span };
}

/**
 * The window that shows frames [lo, hi) with some context: `view` itself when it already
 * does, else one at least as wide (and 3× the span) centred on them, inside the episode.
 * @param {Window} view
 * @param {number} lo
 * @param {number} hi
 * @param {number} frames
 * @returns {Window}
 */
export function reveal(view, lo, hi, frames) {
  if (lo >= view.min && hi <= view.max) return view;
  const span = Math.min(frames, Math.max(view.max - view.min, 3 * (hi - lo), 16));
  const min = Math.max(0, Math.min(frames - span, (lo + hi) / 2 - span / 2));
  return { min, max: min + span };
}
