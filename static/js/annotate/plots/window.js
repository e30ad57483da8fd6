// @ts-check
/**
 * Stream windows: which window of samples a chart needs for the plots' time window (the fetch
 * policy), fetching it through `api.js` with superseded responses dropped, and turning the
 * server's columnar answer into uPlot's data (x = fractional reference frame).
 *
 * The policy: fetch the view plus `PAD_FRACTION` of it on each side, with `max_points` ≈ the
 * plot's width in pixels (the server answers min/max buckets when that is fewer than the
 * samples, exact samples otherwise). Keep what is loaded while it covers the view and is
 * either exact or still 0.7–1.5 points per pixel; never ask again for what is in flight.
 */

import { streamWindow } from "../api.js";
import { frameToTime, timesToFrames } from "../frametime.js";
import { magnitude, magnitudeBounds } from "./channels.js";

/**
 * @typedef {import("../store.js").Window} Window
 * @typedef {{x0: number, x1: number, points: number}} Want  a window to fetch, in frames
 * @typedef {Want & {exact: boolean}} Loaded  what a chart holds: `points` as received
 * @typedef {{stream?: string, channel_names?: string[], mode: string, t_ns: number[],
 *   first_index?: number, values?: (number | null)[][], bucket_samples?: number,
 *   min?: (number | null)[][], max?: (number | null)[][]}} StreamWindow
 */

/** Fetched windows reach this fraction of the view beyond each side (a pan needs no fetch). */
export const PAD_FRACTION = 0.1;
/** The most points one request asks for. */
const MAX_POINTS = 20000;

/**
 * The window a chart should fetch for `view`, or null when what it has or is fetching will do.
 * @param {Window} view
 * @param {number} width  the plot area's width in CSS pixels
 * @param {number} maxX  the last frame
 * @param {Loaded | null} loaded
 * @param {Want | null} pending
 * @returns {Want | null}
 */
export function planFetch(view, width, maxX, loaded, pending) {
  if (!(width > 0)) return null;
  const span = view.max - view.min;
  const pad = span * PAD_FRACTION;
  const x0 = Math.max(0, view.min - pad);
  const x1 = Math.min(maxX, view.max + pad);
  const points = Math.min(MAX_POINTS, Math.max(4, Math.round((width * (x1 - x0)) / span)));
  if (pending && pending.x0 === x0 && pending.x1 === x1 && pending.points === points) return null;
  if (!pending && loaded && loaded.x0 <= view.min + 1e-9 && loaded.x1 >= view.max - 1e-9) {
    if (loaded.exact) return null;
    const inView = (loaded.points * span) / Math.max(1e-9, loaded.x1 - loaded.x0);
    if (inView >= 0.7 * width && inView <= 1.5 * width) return null;
  }
  return { x0, x1, points };
}

/**
 * uPlot's columns for one chart from a stream window: x, then per channel its values twice
 * (exact) or its minimum and maximum (min/max). Columns are matched by channel name when the
 * response names them; a missing column is all gaps.
 * @param {StreamWindow} body
 * @param {import("./channels.js").ChannelSpec[]} channels
 * @param {string[] | undefined} streamNames  the stream's channel names, in `src` order
 * @param {ArrayLike<number>} frameT
 * @returns {{data: ArrayLike<number | null>[], n: number, minmax: boolean}}
 */
export function windowData(body, channels, streamNames, frameT) {
  const t = Array.isArray(body.t_ns) ? body.t_ns : [];
  const n = t.length;
  const minmax = body.mode === "minmax";
  const respNames = Array.isArray(body.channel_names) ? body.channel_names : [];
  /** @param {number} src */
  const column = (src) => {
    const name = streamNames?.[src];
    return name !== undefined && respNames.includes(name) ? respNames.indexOf(name) : src;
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
  /** @type {ArrayLike<number | null>[]} */
  const data = [timesToFrames(t, frameT)];
  for (const ch of channels) {
    if (!minmax) {
      const v = ch.mag ? magnitude(ch.mag.map((s) => pick(body.values, s)), n) : pick(body.values, ch.src);
      data.push(v, v);
    } else if (ch.mag) {
      const [lo, hi] = magnitudeBounds(ch.mag.map((s) => pick(body.min, s)), ch.mag.map((s) => pick(body.max, s)), n);
      data.push(lo, hi);
    } else {
      data.push(pick(body.min, ch.src), pick(body.max, ch.src));
    }
  }
  return { data, n, minmax };
}

/**
 * One chart's fetching: at most one request in flight (a new one aborts the old), and a
 * response that a newer request superseded is dropped.
 */
export class WindowLoader {
  /** @type {Loaded | null} */
  loaded = null;
  /** @type {Want | null} */
  pending = null;
  #req = 0;
  /** @type {AbortController | null} */
  #abort = null;

  /**
   * @param {string | number} episode
   * @param {string} stream
   * @param {ArrayLike<number>} frameT
   * @param {{busy(on: boolean): void, data(body: StreamWindow, want: Want): void, error(message: string): void}} on
   */
  constructor(episode, stream, frameT, on) {
    this.episode = episode;
    this.stream = stream;
    this.frameT = frameT;
    this.on = on;
  }

  /**
   * Fetches what `planFetch` asks for, if anything.
   * @param {Window} view
   * @param {number} width
   * @param {number} maxX
   */
  update(view, width, maxX) {
    const want = planFetch(view, width, maxX, this.loaded, this.pending);
    if (want) this.fetch(want);
  }

  /** @param {Want} want */
  async fetch(want) {
    this.#abort?.abort();
    const abort = new AbortController();
    this.#abort = abort;
    const token = ++this.#req;
    this.pending = want;
    this.on.busy(true);
    const start = Math.floor(frameToTime(want.x0, this.frameT));
    const end = Math.ceil(frameToTime(want.x1, this.frameT));
    try {
      const body = await streamWindow(this.episode, this.stream, start, end, want.points, abort.signal);
      if (token !== this.#req) return;
      this.loaded = { ...want, points: Array.isArray(body.t_ns) ? body.t_ns.length : 0, exact: body.mode !== "minmax" };
      this.on.data(body, want);
    } catch (err) {
      if (token !== this.#req || abort.signal.aborted) return;
      this.on.error(err instanceof Error ? err.message : String(err));
    } finally {
      if (token === this.#req) {
        this.pending = null;
        this.#abort = null;
        this.on.busy(false);
      }
    }
  }

  /** Drops the request in flight; its answer will be ignored, and the next `update` asks again. */
  cancel() {
    this.#req += 1;
    this.#abort?.abort();
    this.#abort = null;
    if (this.pending) {
      // Left pending, the same window would count as in flight and never be fetched again.
      this.pending = null;
      this.on.busy(false);
    }
  }
}
