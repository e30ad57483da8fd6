// @ts-check
/**
 * Episode time ↔ reference-frame index. Sample times (ns) of every stream are mapped onto the
 * fractional reference-frame index through the reference camera's frame times, so the integer
 * frame index is the position everywhere (the plots' x axis included). Pure functions.
 */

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
export function timesToFrames(ts, frameT) {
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
 * The episode time of each reference frame: the alignment's, or (no alignment) frames spread
 * evenly over the episode.
 * @param {any} episode  with `frame_count` and `duration_ns`
 * @param {any} alignment  with `frame_t_ns`, or nothing
 * @returns {ArrayLike<number>}
 */
export function frameTimes(episode, alignment) {
  if (alignment && Array.isArray(alignment.frame_t_ns) && alignment.frame_t_ns.length > 0) return alignment.frame_t_ns;
  const count = Math.max(1, Number(episode.frame_count) || 1);
  const duration = Number(episode.duration_ns) || 0;
  return Float64Array.from({ length: count }, (_v, k) => (count > 1 ? (duration * k) / (count - 1) : 0));
}
