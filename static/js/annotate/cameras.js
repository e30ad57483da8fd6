// @ts-check
/**
 * The camera panels: one canvas per camera, all showing the same reference frame (each camera
 * its own nearest frame, from the ingest-time alignment). Any panel can be enlarged.
 */

import { FrameCache } from "./frames.js";

/** Decoded-frame budget for all cameras together. */
const BUDGET = 384 * 1024 * 1024;

export class Cameras {
  /**
   * @param {HTMLElement} root
   * @param {any} episode
   * @param {any} alignment
   */
  constructor(root, episode, alignment) {
    this.root = root;
    this.episode = episode;
    this.alignment = alignment;
    /** @type {{name: string, canvas: HTMLCanvasElement, ctx: CanvasRenderingContext2D, label: HTMLElement,
     *   cache: FrameCache, panel: HTMLElement, shown: number}[]} */
    this.panels = [];
    /** @type {() => void} */
    this.onLoad = () => {};
    root.dataset.count = String(episode.cameras.length);
    for (const cam of episode.cameras) {
      const panel = document.createElement("figure");
      panel.className = "camera";
      const canvas = document.createElement("canvas");
      canvas.width = cam.width;
      canvas.height = cam.height;
      canvas.dataset.camera = cam.name;
      if (cam.color_order === "bgr") canvas.classList.add("bgr");
      const cap = document.createElement("figcaption");
      const name = document.createElement("span");
      name.textContent = cam.name;
      const label = document.createElement("span");
      label.className = "frame-no";
      const enlarge = document.createElement("button");
      enlarge.type = "button";
      enlarge.className = "link";
      enlarge.textContent = "enlarge";
      enlarge.addEventListener("click", () => this.toggleEnlarge(panel));
      canvas.addEventListener("dblclick", () => this.toggleEnlarge(panel));
      cap.append(name, label, enlarge);
      panel.append(canvas, cap);
      root.append(panel);
      const ctx = canvas.getContext("2d");
      if (!ctx) throw new Error("no 2D canvas");
      const cache = new FrameCache(episode.id, cam, BUDGET / episode.cameras.length);
      cache.onLoad = () => this.onLoad();
      this.panels.push({ name: cam.name, canvas, ctx, label, cache, panel, shown: -1 });
    }
  }

  /** @param {HTMLElement} panel */
  toggleEnlarge(panel) {
    const on = !panel.classList.contains("enlarged");
    for (const p of this.panels) p.panel.classList.remove("enlarged");
    panel.classList.toggle("enlarged", on);
    this.root.classList.toggle("has-enlarged", on);
  }

  /** @param {number} i  enlarges camera i (or restores the grid when it already is) */
  enlarge(i) {
    const p = this.panels[i];
    if (p) this.toggleEnlarge(p.panel);
  }

  /**
   * The camera frame shown for reference frame k.
   * @param {number} cam
   * @param {number} k
   */
  cameraFrame(cam, k) {
    return this.alignment.cameras[this.panels[cam].name][k];
  }

  /** @param {number} k  whether every camera has reference frame k decoded */
  ready(k) {
    return this.panels.every((p, i) => p.cache.has(this.cameraFrame(i, k)));
  }

  /**
   * Paints reference frame k on every camera. A camera whose frame is not decoded yet is
   * cleared and marked loading, never left showing another frame. Returns whether all painted.
   * @param {number} k
   */
  paint(k) {
    let all = true;
    this.panels.forEach((p, i) => {
      const f = this.cameraFrame(i, k);
      const bm = p.cache.get(f);
      if (bm) {
        if (p.shown !== f) {
          p.ctx.drawImage(bm, 0, 0, p.canvas.width, p.canvas.height);
          p.shown = f;
        }
        p.panel.classList.remove("loading");
      } else {
        all = false;
        if (p.shown !== -1) {
          p.ctx.clearRect(0, 0, p.canvas.width, p.canvas.height);
          p.shown = -1;
        }
        p.panel.classList.add("loading");
        p.cache.ensure(f).catch(() => {});
      }
      p.canvas.dataset.frame = bm ? String(f) : "";
      p.label.textContent = `frame ${f}`;
    });
    return all;
  }

  /**
   * Prefetches reference frames from..to on every camera.
   * @param {number} from
   * @param {number} to
   */
  prefetch(from, to) {
    const n = this.alignment.frame_t_ns.length;
    this.panels.forEach((p, i) => {
      const a = this.cameraFrame(i, Math.max(0, Math.min(n - 1, from)));
      const b = this.cameraFrame(i, Math.max(0, Math.min(n - 1, to)));
      p.cache.prefetch(a, b);
    });
  }
}
