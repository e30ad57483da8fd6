// @ts-check
/**
 * Playback: every frame in order, in lockstep on every camera, never ahead of its pictures.
 *
 * While the store says `playing`, one `requestAnimationFrame` loop dispatches `advance` when
 * the next frame is due (by the reference camera's own timestamps, divided by the speed) and
 * decoded on every camera: playback can slow down, it never skips. At the last frame it
 * dispatches `pause`. This module only dispatches; play, pause and speed come from the store.
 */

/**
 * @typedef {{played: number, late: number, stalls: number}} PlaybackPerf
 *   frames advanced; advances later than one frame interval; animation frames spent waiting for pictures
 */

/**
 * @param {{
 *   store: import("./store.js").Store,
 *   cameras: {ready(k: number): boolean, prefetch(from: number, to: number): void},
 *   frameTimes: ArrayLike<number>,
 *   perf: PlaybackPerf,
 * }} deps  `frameTimes`: the episode time (ns) of each reference frame
 */
export function startPlayback({ store, cameras, frameTimes, perf }) {
  const frames = store.frames;
  let due = 0;
  // Each start of playback gets its own loop; a loop that is no longer the latest ends.
  let loop = 0;

  /** @param {number} k  ms from frame k to the next one at the current speed */
  function interval(k) {
    const next = frameTimes[Math.min(k + 1, frames - 1)] - frameTimes[k];
    return (next > 0 ? next / 1e6 : 1000 / 30) / store.speed;
  }

  /**
   * @param {number} mine
   * @param {number} now
   */
  function tick(mine, now) {
    if (!store.playing || mine !== loop) return;
    const k = store.frame;
    cameras.prefetch(k, k + Math.ceil(48 * store.speed));
    if (now >= due) {
      if (k + 1 >= frames) {
        store.dispatch({ type: "pause" });
        return;
      }
      if (cameras.ready(k + 1)) {
        if (now - due > interval(k)) perf.late += 1;
        due = Math.max(due + interval(k), now - interval(k));
        store.dispatch({ type: "advance" });
        perf.played += 1;
      } else {
        perf.stalls += 1;
      }
    }
    requestAnimationFrame((t) => tick(mine, t));
  }

  store.subscribe((c) => {
    if (!c.playingChanged || !store.playing) return;
    due = performance.now();
    const mine = ++loop;
    requestAnimationFrame((t) => tick(mine, t));
  });
}
