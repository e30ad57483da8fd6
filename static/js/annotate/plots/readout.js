// @ts-check
/**
 * The numeric readout beneath each chart: every channel's value at the current frame, from
 * `GET …/frames/{k}/values`. At most one request is in flight; when it returns and the frame
 * has moved on, the latest frame is asked for next (the frames in between are skipped), so a
 * scrub ends on the right numbers. The last `VALUES_CACHE` answers are kept.
 */

import { frameValues } from "../api.js";
import { norm3 } from "./channels.js";
import { formatSeconds } from "./view.js";

/**
 * @typedef {{sample_index: number, t_ns: number, channel_names?: string[],
 *   values: (number | null)[]}} SampleAt
 * @typedef {{frame: number, t_ns: number, streams: Record<string, SampleAt>}} FrameValues
 * @typedef {{stream: {name: string}, sampleEl: HTMLElement,
 *   channels: {src: number, mag: number[] | null, value: HTMLElement}[]}} ReadoutChart
 */

const VALUES_CACHE = 256;

/**
 * A value as the readout shows it: 4 significant-ish decimals, exponent notation when tiny or huge.
 * @param {number | null | undefined} v
 * @returns {string}
 */
export function formatValue(v) {
  if (v === null || v === undefined || !Number.isFinite(v)) return "—";
  const a = Math.abs(v);
  if (a !== 0 && (a >= 1e5 || a < 1e-3)) return v.toExponential(2);
  return v.toFixed(a >= 100 ? 1 : a >= 1 ? 3 : 4);
}

export class Readout {
  /** @type {Map<number, FrameValues>} frame → its values, oldest first */
  #cache = new Map();
  #wanted = -1;
  #busy = false;
  /** @type {AbortController | null} */
  #abort = null;
  #closed = false;

  /**
   * @param {string | number} episode
   * @param {ReadoutChart[]} charts
   */
  constructor(episode, charts) {
    this.episode = episode;
    this.charts = charts;
  }

  /** Whether a frame was asked for yet. */
  get started() {
    return this.#wanted >= 0;
  }

  /** @param {number} k  shows the values at frame k, now if known, else when they arrive */
  request(k) {
    this.#wanted = k;
    const hit = this.#cache.get(k);
    if (hit) {
      this.#show(hit);
      return;
    }
    if (!this.#busy) this.#load(k);
  }

  /** @param {number} k */
  async #load(k) {
    this.#busy = true;
    this.#abort = new AbortController();
    try {
      const body = await frameValues(this.episode, k, this.#abort.signal);
      if (this.#closed) return;
      this.#cache.set(k, body);
      if (this.#cache.size > VALUES_CACHE) {
        const oldest = this.#cache.keys().next().value;
        if (oldest !== undefined) this.#cache.delete(oldest);
      }
      this.#show(body);
    } catch {
      if (this.#closed) return;
      if (k === this.#wanted) this.#show(null);
    } finally {
      this.#busy = false;
      this.#abort = null;
    }
    if (this.#closed || this.#wanted === k) return;
    const hit = this.#cache.get(this.#wanted);
    if (hit) this.#show(hit);
    else this.#load(this.#wanted);
  }

  /** @param {FrameValues | null} body */
  #show(body) {
    for (const chart of this.charts) {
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

  /** Stops: the request in flight is aborted and nothing is shown any more. */
  close() {
    this.#closed = true;
    this.#abort?.abort();
  }
}
