// End-to-end: the annotate page's layout at desktop sizes. At 1600×1000 the cameras, the
// transport bar, the timeline and the first plots (force/torque and gripper, the ones contact
// and release are found on) are on screen together without scrolling the page, the submit
// buttons too, with the reasons a submit is refused right above them. A plain wheel over the
// timeline or a plot scrolls (no zoom); Ctrl+wheel zooms. Collapsing and reordering plots
// works from the keyboard, a collapsed plot fetches nothing, and both survive a reload.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { join } from "node:path";
import { mkdirSync } from "node:fs";
import { startServer, launchBrowser, watchErrors, keyboardLogin, nextPaint } from "./harness.mjs";

/** @type {Awaited<ReturnType<typeof startServer>>} */
let server;
/** @type {import("playwright-core").Browser} */
let browser;

before(async () => {
  server = await startServer();
  browser = await launchBrowser();
});

after(async () => {
  await browser?.close();
  await server?.stop();
});

/**
 * Logs in and opens the next assignment, and waits for the plots' first data.
 * @param {import("playwright-core").Page} page
 * @param {string} user
 */
async function openNext(page, user) {
  await page.goto(`${server.url}/login`);
  await keyboardLogin(page, server, user);
  const project = await page.getAttribute("a:text('Demo pick-place')", "href");
  await page.goto(`${server.url}${project}/queue`);
  await page.waitForSelector("#start-next:focus");
  await page.keyboard.press("Enter");
  await page.waitForURL(/\/annotate\/\d+$/);
  await ready(page);
}

/** @param {import("playwright-core").Page} page */
async function ready(page) {
  await page.waitForSelector("#annotate[data-ready=true]");
  await page.waitForSelector(".plot-card:not(.is-loading) .plot-status:text-matches('exact|min/max')");
  await nextPaint(page);
}

/**
 * Bounding boxes (viewport coordinates) of the first element matching each selector.
 * @param {import("playwright-core").Page} page
 * @param {string[]} selectors
 */
async function boxes(page, selectors) {
  return page.evaluate((sels) => sels.map((s) => {
    const e = document.querySelector(s);
    if (!e) throw new Error(`no ${s}`);
    const r = e.getBoundingClientRect();
    return { sel: s, top: r.top, bottom: r.bottom, left: r.left, right: r.right, height: r.height };
  }), selectors);
}

/**
 * Asserts each box is wholly inside the viewport and not empty.
 * @param {import("playwright-core").Page} page
 * @param {string[]} selectors
 */
async function assertOnScreen(page, selectors) {
  const { w, h } = await page.evaluate(() => ({ w: innerWidth, h: innerHeight }));
  for (const b of await boxes(page, selectors)) {
    assert.ok(b.height > 0 && b.top >= 0 && b.bottom <= h && b.left >= 0 && b.right <= w,
      `${b.sel} on screen: ${JSON.stringify(b)} in ${w}×${h}`);
  }
}

/** @param {import("playwright-core").Page} page */
async function cardOrder(page) {
  return page.$$eval(".plot-card", (cards) => cards.map((c) => c.getAttribute("aria-label")));
}

/** @param {import("playwright-core").Page} page */
function views(page) {
  return page.evaluate(() => /** @type {any} */ (window).__cairn.views());
}

/**
 * Wheels once at the centre of `selector` (with `modifier` held) and returns whether the page's
 * handler took the event (preventDefault) — a plain wheel must be left to the browser to scroll.
 * @param {import("playwright-core").Page} page
 * @param {string} selector
 * @param {number} dy
 * @param {string} [modifier]
 */
async function wheelAt(page, selector, dy, modifier) {
  const box = await page.locator(selector).first().boundingBox();
  assert.ok(box, `${selector} has a box`);
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.evaluate(() => {
    const w = /** @type {any} */ (window);
    w.__wheelTaken = null;
    document.addEventListener("wheel", (e) => { w.__wheelTaken = e.defaultPrevented; }, { once: true });
  });
  if (modifier) await page.keyboard.down(modifier);
  await page.mouse.wheel(0, dy);
  if (modifier) await page.keyboard.up(modifier);
  await page.waitForFunction(() => /** @type {any} */ (window).__wheelTaken !== null);
  await nextPaint(page);
  return page.evaluate(() => /** @type {any} */ (window).__wheelTaken);
}

test("at 1600×1000 cameras, timeline and the protocol's plots are on screen together; the wheel scrolls, Ctrl+wheel zooms", async () => {
  const context = await browser.newContext({ viewport: { width: 1600, height: 1000 } });
  const page = await context.newPage();
  const errors = watchErrors(page);
  await openNext(page, "annotator");

  // The demo protocol marks contact and release: force/torque and the gripper come first.
  const order = await cardOrder(page);
  assert.deepEqual(order.slice(0, 2), ["Force / torque", "Gripper"], `default order ${order}`);
  assert.equal(await page.evaluate(() => scrollY), 0);
  await assertOnScreen(page, ["#cameras", ".camera canvas", "#transport", "#timeline", ".timeline-bar", ".plots-toolbar",
    ".plot-card:nth-child(1)", ".plot-card:nth-child(2)", "#submit", "#submit-next"]);
  const cams = await page.$$eval(".camera canvas", (cs) => cs.map((c) => c.getBoundingClientRect().height));
  assert.ok(cams.length >= 2 && cams.every((hh) => hh >= 160), `cameras a usable size: ${cams}`);
  assert.match(await page.textContent(".timeline-bar") ?? "", /Ctrl\+wheel to zoom/);

  // Why a submit is refused: right above the buttons, on screen with them.
  await page.click("#submit");
  await page.waitForSelector("#submit-errors:not([hidden])");
  await assertOnScreen(page, ["#submit-errors", "#submit"]);
  const [err, sub] = await boxes(page, ["#submit-errors", "#submit"]);
  assert.ok(err.bottom <= sub.top && sub.top - err.bottom < 16, `the reasons just above Submit: ${err.bottom} / ${sub.top}`);
  const dir = process.env.CAIRN_SCREENSHOTS;
  if (dir) {
    mkdirSync(dir, { recursive: true });
    await page.screenshot({ path: join(dir, "annotate-1600x1000.png") }); // the viewport: what fits is the point
  }

  // A plain wheel over the timeline is the page's: no zoom, not taken.
  const before = await views(page);
  assert.equal(await wheelAt(page, "#timeline", -300), false, "a plain wheel over the timeline is left to the page");
  assert.deepEqual((await views(page)).timeline, before.timeline);
  assert.equal(await wheelAt(page, "#timeline", -300, "Control"), true);
  const zoomed = (await views(page)).timeline;
  assert.ok(zoomed.max - zoomed.min < before.timeline.max - before.timeline.min, `Ctrl+wheel zooms in: ${JSON.stringify(zoomed)}`);
  assert.equal(await wheelAt(page, "#timeline", 200, "Shift"), true);
  const panned = (await views(page)).timeline;
  assert.ok(panned.min > zoomed.min && Math.abs((panned.max - panned.min) - (zoomed.max - zoomed.min)) < 1e-6, "Shift+wheel pans");

  // Over a plot: the plain wheel scrolls the plot stack, Ctrl+wheel zooms the plots.
  assert.equal(await page.$eval("#plots", (p) => p.scrollTop), 0);
  assert.equal(await wheelAt(page, ".plot-card .u-over", 200), false, "a plain wheel over a plot is left to the page");
  await page.waitForFunction(() => (document.getElementById("plots")?.scrollTop ?? 0) > 0);
  assert.deepEqual((await views(page)).plots, before.plots, "and does not zoom the plots");
  await page.$eval("#plots", (p) => { p.scrollTop = 0; });
  assert.equal(await wheelAt(page, ".plot-card .u-over", -300, "Control"), true);
  const plots = (await views(page)).plots;
  assert.ok(plots.max - plots.min < before.plots.max - before.plots.min, `Ctrl+wheel zooms the plots: ${JSON.stringify(plots)}`);
  assert.deepEqual(errors, []);
  await context.close();
});

test("plots collapse and move from the keyboard; a collapsed plot fetches nothing; both survive a reload", async () => {
  const context = await browser.newContext({ viewport: { width: 1600, height: 1000 } });
  const page = await context.newPage();
  const errors = watchErrors(page);
  await openNext(page, "annotator2");
  /** @type {string[]} */
  const windows = [];
  page.on("request", (r) => {
    const m = /\/streams\/([^/?]+)/.exec(r.url());
    if (m) windows.push(decodeURIComponent(m[1]));
  });
  assert.deepEqual((await cardOrder(page)).slice(0, 2), ["Force / torque", "Gripper"]);
  const gripper = ".plot-card[aria-label='Gripper']";
  const ftStream = await page.$eval(".plot-card[aria-label='Force / torque'] .plot-meta", (e) => (e.textContent ?? "").split(" · ")[0]);
  const gripperStream = await page.$eval(`${gripper} .plot-meta`, (e) => (e.textContent ?? "").split(" · ")[0]);

  // Collapse the gripper with the keyboard: its title row stays, its chart goes.
  await page.focus(`${gripper} .plot-toggle`);
  await page.keyboard.press("Enter");
  assert.equal(await page.getAttribute(`${gripper} .plot-toggle`, "aria-expanded"), "false");
  assert.equal(await page.isVisible(`${gripper} .plot-canvas`), false);
  assert.equal(await page.isVisible(`${gripper} .plot-title`), true);
  const [card] = await boxes(page, [gripper]);
  assert.ok(card.height < 60, `a collapsed card is its title row: ${card.height}px`);

  // Zooming refetches the open charts, never the collapsed one.
  windows.length = 0;
  await wheelAt(page, ".plot-card[aria-label='Force / torque'] .u-over", -400, "Control");
  await page.waitForFunction(() => document.querySelector(".plot-card[aria-label='Force / torque']")?.classList.contains("is-loading") === false);
  await page.waitForTimeout(300);
  assert.ok(windows.includes(ftStream), `force/torque refetched: ${windows}`);
  assert.ok(!windows.includes(gripperStream), `the collapsed gripper fetched nothing: ${windows}`);

  // Move joint positions to the top: Enter on its up button, twice; the focus stays with it.
  await page.focus("button[aria-label='Move Joint positions up']");
  await page.keyboard.press("Enter");
  assert.deepEqual((await cardOrder(page)).slice(0, 3), ["Force / torque", "Joint positions", "Gripper"]);
  await page.keyboard.press("Enter");
  const moved = await cardOrder(page);
  assert.deepEqual(moved.slice(0, 3), ["Joint positions", "Force / torque", "Gripper"]);
  assert.equal(await page.getAttribute("button[aria-label='Move Joint positions up']", "disabled"), "");
  assert.equal(await page.evaluate(() => document.activeElement?.getAttribute("aria-label")), "Move Joint positions down",
    "at the top, the focus goes to the move-down button");

  // Reload: the same order, the gripper still collapsed (and still not fetched).
  windows.length = 0;
  await page.reload();
  await ready(page);
  assert.deepEqual(await cardOrder(page), moved);
  assert.equal(await page.getAttribute(`${gripper} .plot-toggle`, "aria-expanded"), "false");
  assert.ok(!windows.includes(gripperStream), `collapsed after a reload: not fetched (${windows})`);

  // Expanding it draws it (and fetches its data).
  await page.click(`${gripper} .plot-toggle`);
  await page.waitForSelector(`${gripper} .plot-status:text-matches('exact|min/max')`);
  const [open] = await boxes(page, [`${gripper} .plot-canvas`]);
  assert.ok(open.height > 60, `expanded: ${open.height}px`);
  assert.ok(windows.includes(gripperStream));
  assert.deepEqual(errors, []);
  await context.close();
});

for (const [w, h] of [[1280, 800], [1920, 1080]]) {
  test(`at ${w}×${h} the cameras, the timeline, the first plot and Submit are on screen, nothing overflows sideways`, async () => {
    const context = await browser.newContext({ viewport: { width: w, height: h } });
    const page = await context.newPage();
    const errors = watchErrors(page);
    await openNext(page, "annotator");
    await assertOnScreen(page, ["#cameras", "#transport", "#timeline", ".plot-card:nth-child(1)", "#submit"]);
    assert.ok(await page.evaluate(() => document.documentElement.scrollWidth <= innerWidth), "no sideways scroll");
    assert.deepEqual(errors, []);
    await context.close();
  });
}
