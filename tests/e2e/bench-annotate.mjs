// Browser performance of the annotate page, measured in real Chromium (not a test: it prints
// figures for docs/benchmarks.md). Run with a release build:
//   cargo build --release --bin cairn && CAIRN_BIN=target/release/cairn node tests/e2e/bench-annotate.mjs
// Measures: step one frame → all three cameras painted (p50/p95 over 300 steps); playback of a
// 60 s episode at 1× (frames played, skipped, late, stalls); plot redraw times while zooming.
import { startServer, launchBrowser, loginPage } from "./harness.mjs";

const server = await startServer(["--episodes", "1", "--seconds", "60", "--cameras", "3"]);
const browser = await launchBrowser();
const page = await loginPage(server, await browser.newContext({ viewport: { width: 1600, height: 1000 } }), "annotator");
const project = await page.getAttribute("a:text('Demo pick-place')", "href");
await page.goto(`${server.url}${project}/queue`);
await page.click("#start-next");
await page.waitForSelector("#annotate[data-ready=true]");
await page.waitForSelector("#frame-readout[data-painted='0']");
const cameras = await page.locator("#cameras canvas").count();
const frames = Number((await page.textContent("#frame-readout") ?? "").match(/\/ (\d+)/)?.[1]) + 1;

/** @param {number[]} xs @param {number} p */
const pct = (xs, p) => [...xs].sort((a, b) => a - b)[Math.min(xs.length - 1, Math.floor(xs.length * p))];

// 1. Stepping: 300 single steps, each waiting for every camera to paint.
for (let k = 1; k <= 300; k++) {
  await page.keyboard.press("ArrowRight");
  await page.waitForSelector(`#frame-readout[data-painted='${k}']`);
}
const steps = await page.evaluate(() => /** @type {any} */ (window).__cairn.perf.stepPaints);
console.log(`step → ${cameras} cameras painted: ${steps.length} steps, p50 ${pct(steps, 0.5).toFixed(1)} ms, ` +
  `p95 ${pct(steps, 0.95).toFixed(1)} ms, max ${Math.max(...steps).toFixed(1)} ms`);

// 2. Playback from the start at 1× to the end.
await page.keyboard.press("Home");
await page.waitForSelector("#frame-readout[data-painted='0']");
await page.evaluate(() => Object.assign(/** @type {any} */ (window).__cairn.perf, { played: 0, late: 0, stalls: 0 }));
const t0 = Date.now();
await page.keyboard.press(" ");
await page.waitForSelector(`#frame-readout[data-painted='${frames - 1}']`, { timeout: 180_000 });
const wall = (Date.now() - t0) / 1000;
const perf = await page.evaluate(() => /** @type {any} */ (window).__cairn.perf);
console.log(`playback 1×, ${cameras} cameras, ${frames} frames (${(frames / 30).toFixed(0)} s at 30 fps): ` +
  `${perf.played} frames played in ${wall.toFixed(1)} s, skipped ${frames - 1 - perf.played}, ` +
  `late ${perf.late}, animation frames spent waiting for pictures ${perf.stalls}`);

// 3. Plots: Ctrl+wheel-zoom in and out over the force/torque chart (a plain wheel scrolls).
await page.evaluate(() => performance.clearMeasures("plot-redraw"));
const ft = page.locator(".plot-card[aria-label='Force / torque'] .u-over");
await ft.scrollIntoViewIfNeeded();
await page.waitForTimeout(1000); // the chart fetches its data once it is in view
const box = await ft.boundingBox();
if (box) {
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.keyboard.down("Control");
  for (let i = 0; i < 30; i++) {
    await page.mouse.wheel(0, i < 15 ? -240 : 240);
    await page.waitForTimeout(80);
  }
  await page.keyboard.up("Control");
  await page.waitForTimeout(500);
}
const redraws = await page.evaluate(() => performance.getEntriesByName("plot-redraw").map((e) => e.duration));
console.log("plot redraws while zooming (demo streams: joints 250 Hz, F/T 500 Hz, gripper 100 Hz, 60 s): " +
  `${redraws.length} redraws, p50 ${pct(redraws, 0.5).toFixed(1)} ms, p95 ${pct(redraws, 0.95).toFixed(1)} ms`);
await browser.close();
await server.stop();
