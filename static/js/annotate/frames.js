// @ts-check
/**
 * Camera frames: fetched in runs of 16 (one request each), decoded off the main thread with
 * createImageBitmap, kept in a cache capped by decoded bytes, and prefetched ahead of the
 * playhead. `get(k)` never returns another frame than k: a frame not yet decoded is `null`,
 * and the caller shows "loading" rather than a stale picture.
 */

import { fetchFrames } from "./api.js";

const RUN = 16;

export class FrameCache {
  /**
   * @param {number} episode
   * @param {{name: string, frame_count: number, width: number, height: number}} camera
   * @param {number} byteCap  decoded-bitmap budget for this camera
   */
  constructor(episode, camera, byteCap) {
    this.episode = episode;
    this.camera = camera;
    this.frameBytes = Math.max(1, camera.width * camera.height * 4);
    this.capacity = Math.max(2 * RUN, Math.floor(byteCap / this.frameBytes));
    /** @type {Map<number, ImageBitmap>} */
    this.bitmaps = new Map();
    /** @type {Map<number, Promise<void>>} runs in flight, by first frame */
    this.loading = new Map();
    /** @type {() => void} */
    this.onLoad = () => {};
  }

  /** @param {number} k */
  get(k) {
    const b = this.bitmaps.get(k);
    if (b) {
      // Refresh its place in the LRU order.
      this.bitmaps.delete(k);
      this.bitmaps.set(k, b);
    }
    return b ?? null;
  }

  /** @param {number} k */
  has(k) {
    return this.bitmaps.has(k);
  }

  /**
   * Makes sure the run holding frame k is loaded or loading.
   * @param {number} k
   * @returns {Promise<void>}
   */
  ensure(k) {
    if (k < 0 || k >= this.camera.frame_count) return Promise.resolve();
    if (this.bitmaps.has(k)) return Promise.resolve();
    const start = Math.floor(k / RUN) * RUN;
    const inflight = this.loading.get(start);
    if (inflight) return inflight;
    const p = this.load(start).finally(() => this.loading.delete(start));
    this.loading.set(start, p);
    return p;
  }

  /** @param {number} start */
  async load(start) {
    const count = Math.min(RUN, this.camera.frame_count - start);
    const blobs = await fetchFrames(this.episode, this.camera.name, start, count);
    const bitmaps = await Promise.all(blobs.map((b) => createImageBitmap(b)));
    bitmaps.forEach((bm, i) => {
      const old = this.bitmaps.get(start + i);
      if (old) old.close();
      this.bitmaps.set(start + i, bm);
    });
    this.evict();
    this.onLoad();
  }

  evict() {
    while (this.bitmaps.size > this.capacity) {
      const oldest = this.bitmaps.keys().next().value;
      if (oldest === undefined) break;
      this.bitmaps.get(oldest)?.close();
      this.bitmaps.delete(oldest);
    }
  }

  /**
   * Prefetches frames from..to (camera frame numbers), nearest first.
   * @param {number} from
   * @param {number} to
   */
  prefetch(from, to) {
    for (let k = Math.max(0, from); k <= Math.min(to, this.camera.frame_count - 1); k += RUN) {
      if (this.loading.size >= 4) break;
      this.ensure(k).catch(() => {});
    }
  }
}
