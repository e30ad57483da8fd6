// @ts-check
/**
 * View analytics for the quality gates: which frames each camera actually displayed (as
 * inclusive ranges), active time (input or playback within the last 30 s), playback speeds,
 * seeks, time to first input, and active time per annotation type (`effort.js`: time waits,
 * unattributed, until the change it led to). Sent as a heartbeat every 5 s and when the page
 * is hidden.
 */

import { call } from "./api.js";
import { EFFORT_TYPES } from "./effort.js";

const IDLE_MS = 30_000;

export class Analytics {
  /** @param {number} assignment */
  constructor(assignment) {
    this.assignment = assignment;
    /** @type {Record<string, number[][]>} */
    this.displayed = {};
    /** @type {Record<string, number>} last frame recorded per camera */
    this.last = {};
    this.activeMs = 0;
    /** Active time not attributed to a type yet, ms. */
    this.pendingMs = 0;
    /** @type {Record<string, number>} attributed since the last heartbeat, ms */
    this.typeMs = {};
    /** @type {Set<number>} */
    this.speeds = new Set();
    this.seeks = 0;
    this.opened = performance.now();
    /** @type {number | null} */
    this.firstInput = null;
    this.firstInputSent = false;
    this.lastInput = -Infinity;
    this.playing = false;
    this.tick = performance.now();
    for (const type of ["keydown", "pointerdown", "wheel", "input"]) {
      document.addEventListener(type, () => this.input(), { passive: true, capture: true });
    }
    setInterval(() => this.accumulate(), 1000);
    setInterval(() => this.send(false), 5000);
    document.addEventListener("visibilitychange", () => {
      if (document.visibilityState === "hidden") this.send(true);
    });
  }

  input() {
    const now = performance.now();
    if (this.firstInput === null) this.firstInput = Math.round(now - this.opened);
    this.accumulate();
    this.lastInput = now;
  }

  /** Adds the time since the last tick if the annotator was active in it. */
  accumulate() {
    const now = performance.now();
    if (this.playing || now - this.lastInput < IDLE_MS) {
      this.activeMs += now - this.tick;
      this.pendingMs += now - this.tick;
    }
    this.tick = now;
  }

  /**
   * The annotator changed part `type` of the record: the active time since the last change
   * was spent on it.
   * @param {import("./effort.js").EffortType} type
   */
  worked(type) {
    this.accumulate();
    this.typeMs[type] = (this.typeMs[type] ?? 0) + this.pendingMs;
    this.pendingMs = 0;
  }

  /** @param {boolean} on @param {number} speed */
  playback(on, speed) {
    this.accumulate();
    this.playing = on;
    if (on) this.speeds.add(speed);
  }

  seek() {
    this.seeks += 1;
  }

  /**
   * Records that `camera` displayed its frame `k`.
   * @param {string} camera
   * @param {number} k
   */
  shown(camera, k) {
    const ranges = (this.displayed[camera] ??= []);
    const last = ranges[ranges.length - 1];
    if (last && k >= last[0] && k <= last[1] + 1) {
      last[1] = Math.max(last[1], k);
    } else if (last && k === last[0] - 1) {
      last[0] = k;
    } else {
      ranges.push([k, k]);
    }
    this.last[camera] = k;
  }

  /** @param {boolean} leaving  use a keepalive request (the page is going away) */
  async send(leaving) {
    this.accumulate();
    const body = {
      displayed: this.displayed,
      active_ms: Math.round(this.activeMs),
      speeds: [...this.speeds],
      seeks: this.seeks,
      first_input_ms: this.firstInputSent ? null : this.firstInput,
      type_ms: Object.fromEntries(EFFORT_TYPES.filter((t) => this.typeMs[t] > 0)
        .map((t) => [t, Math.min(600_000, Math.round(this.typeMs[t]))])),
    };
    if (Object.keys(body.displayed).length === 0 && body.active_ms === 0 && !body.first_input_ms
      && Object.keys(body.type_ms).length === 0) return;
    // What is over one heartbeat's bound (a long watch before the first mark) goes next time.
    const typeMs = /** @type {Record<string, number>} */ (body.type_ms);
    for (const [t, ms] of Object.entries(typeMs)) this.typeMs[t] -= ms;
    this.displayed = {};
    this.activeMs = 0;
    this.speeds = new Set(this.playing ? [...this.speeds].slice(-1) : []);
    this.seeks = 0;
    if (body.first_input_ms !== null) this.firstInputSent = true;
    const path = `/api/v1/assignments/${this.assignment}/heartbeat`;
    if (leaving) {
      fetch(path, {
        method: "POST", keepalive: true, credentials: "same-origin",
        headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
      }).catch(() => {});
      return;
    }
    try {
      const r = await call("POST", path, body);
      this.coverage = r.coverage;
    } catch {
      // Put the ranges back: the next heartbeat carries them.
      for (const [cam, ranges] of Object.entries(body.displayed)) {
        for (const [a, b] of ranges) for (let k = a; k <= b; k++) this.shown(cam, k);
      }
      this.activeMs += body.active_ms;
      for (const [t, ms] of Object.entries(typeMs)) this.typeMs[t] = (this.typeMs[t] ?? 0) + ms;
    }
  }
}
