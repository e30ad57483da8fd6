// End-to-end reconciliation with the player: two annotators label two episodes through the API
// (known marks, so the differences' frames are known), then a reviewer in Chromium watches the
// episode on the reconcile page (cameras, plots, both lanes), jumps from difference to
// difference with N / P, chooses A or B per field and saves, landing on the next item; and
// sends the other item's annotation back with a comment that its annotator then sees.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { startServer, launchBrowser, watchErrors, screenshot, loginPage, press } from "./harness.mjs";

/** @type {Awaited<ReturnType<typeof startServer>>} */
let server;
/** @type {import("playwright-core").Browser} */
let browser;
/** The demo project's page path (`/projects/<id>`) and id. */
let project = "";
let projectId = 0;
/** The two episodes, lower id first: the first is the disagreement the reviewer resolves. */
let episodes = /** @type {number[]} */ ([]);

const INSTRUCTIONS = ["pick up the small red cube and place it on the white tray",
  "take the small red cube and put it on the white tray"];

/**
 * A record over the demo's 60-frame episodes: four phases cut at `cuts`, and `events`.
 * @param {{cuts?: number[], events?: [string, number][], success?: boolean, score?: number, cause?: string | null,
 *   borderline?: boolean, instruction: string}} o
 */
function record({ cuts = [15, 30, 45], events = [["first_contact", 14], ["release", 46]], success = true, score = 90,
  cause = null, borderline = false, instruction }) {
  const ends = [...cuts, 60];
  const segments = ["reach", "grasp", "transport", "place"].map((phase, i) => (
    { phase, start_frame: i === 0 ? 0 : ends[i - 1], end_frame: ends[i], arm: null }));
  return { success, score, failure_cause: cause, borderline, confidence: 0.8, difficulty: 0.3, instruction,
    segments, events: events.map(([type, frame]) => ({ type, frame, arm: null })), metadata: {} };
}

/**
 * What each annotator submits for each episode. On the first, annotator2 cuts grasp|transport at
 * 38 instead of 30 (8 frames, beyond ±3), marks a stable grasp at 20 that annotator does not,
 * and gives 40 instead of 90: the differences are [stable grasp at 20, boundary at 30].
 * On the second, annotator2 calls the episode a grasp failure, flagged borderline (the detectors call it a success).
 * @param {string} user
 * @param {number} episode
 */
function recordFor(user, episode) {
  const first = episode === episodes[0];
  const instruction = INSTRUCTIONS[first ? 0 : 1];
  if (user === "annotator") return record({ instruction });
  if (first) {
    return record({ instruction, cuts: [15, 38, 45], score: 40,
      events: [["first_contact", 14], ["stable_grasp", 20], ["release", 46]] });
  }
  // The detectors call the episode a success (it is one: the demo scene places the cube), so a
  // failure passes the pre-label gate only flagged borderline, as an annotator sure of it does.
  return record({ instruction, success: false, score: 10, cause: "grasp", borderline: true });
}

/**
 * One annotator's two assignments through the API, as the annotate page would make them: the
 * frames fetched for the assignment, a heartbeat saying they were shown, then the submit.
 * @param {string} user
 */
async function annotateBoth(user) {
  const context = await browser.newContext();
  const page = await loginPage(server, context, user);
  for (let n = 0; n < 2; n++) {
    const view = await api(page, "POST", `/api/v1/projects/${projectId}/next`, {});
    const { id, episode_id: episode } = view.assignment;
    const ep = await api(page, "GET", `/api/v1/episodes/${episode}`);
    const cam = ep.reference_camera;
    await page.evaluate(async ({ episode, cam, frames, id }) => {
      for (let s = 0; s < frames; s += 64) {
        const q = `start=${s}&count=${Math.min(64, frames - s)}&assignment=${id}`;
        const r = await fetch(`/api/v1/episodes/${episode}/cameras/${encodeURIComponent(cam)}/frames?${q}`);
        if (!r.ok) throw new Error(`frames: ${r.status}`);
        await r.arrayBuffer();
      }
    }, { episode, cam, frames: ep.frame_count, id });
    await api(page, "POST", `/api/v1/assignments/${id}/heartbeat`, { displayed: { [cam]: [[0, ep.frame_count - 1]] }, active_ms: 3000 });
    const out = await api(page, "POST", `/api/v1/assignments/${id}/submit`, recordFor(user, episode));
    assert.equal(out.status, "accepted", `${user} on episode ${episode}: ${JSON.stringify(out.gates)}`);
  }
  await context.close();
}

/**
 * A JSON API call from inside `page` (its session cookie, its origin).
 * @param {import("playwright-core").Page} page
 * @param {string} method
 * @param {string} path
 * @param {unknown} [body]
 */
async function api(page, method, path, body) {
  return page.evaluate(async ({ method, path, body }) => {
    const r = await fetch(path, { method, headers: body === undefined ? {} : { "Content-Type": "application/json" },
      body: body === undefined ? undefined : JSON.stringify(body) });
    const text = await r.text();
    if (!r.ok) throw new Error(`${method} ${path}: ${r.status} ${text}`);
    return text ? JSON.parse(text) : null;
  }, { method, path, body });
}

/**
 * The reconciliation items of the project, by episode.
 * @param {import("playwright-core").Page} page
 * @returns {Promise<Map<number, any>>}
 */
async function items(page) {
  const list = await api(page, "GET", `/api/v1/reconciliation?project=${projectId}`);
  return new Map(list.map((/** @type {any} */ i) => [i.episode_id, i]));
}

before(async () => {
  server = await startServer(["--episodes", "2", "--seconds", "2"]);
  browser = await launchBrowser();
  const context = await browser.newContext();
  const lead = await loginPage(server, context, "lead");
  project = (await lead.getAttribute("a:text('Demo pick-place')", "href")) ?? "";
  projectId = Number(project.split("/").pop());
  episodes = (await api(lead, "GET", `/api/v1/projects/${projectId}/episodes`)).episodes.map((/** @type {any} */ e) => e.id)
    .sort((/** @type {number} */ a, /** @type {number} */ b) => a - b);
  assert.equal(episodes.length, 2);
  // The speed-run gate wants 18 s of work on a 30 s protocol; the lead shortens the expected
  // time so that the scripted annotators need not wait (coverage is still checked).
  const current = await api(lead, "GET", `/api/v1/projects/${projectId}/protocol`);
  await api(lead, "PUT", `/api/v1/projects/${projectId}/protocol`, { ...current.protocol, expected_secs: { min: 2, max: 60 } });
  await context.close();
  // One after the other: the item's A is the annotation submitted first (annotator's).
  await annotateBoth("annotator");
  await annotateBoth("annotator2");
});

after(async () => {
  await browser?.close();
  await server?.stop();
});

test("a reviewer watches the episode, jumps between the differences and resolves with A / B per field", async () => {
  const context = await browser.newContext({ viewport: { width: 1600, height: 1000 } });
  const page = await loginPage(server, context, "reviewer");
  const errors = watchErrors(page);
  const open = await items(page);
  const item = open.get(episodes[0]);
  const other = open.get(episodes[1]);
  assert.ok(item && other, "both episodes have an open item");
  assert.deepEqual(item.annotations.map((/** @type {any} */ a) => a.username), ["annotator", "annotator2"]);
  await page.goto(`${server.url}${project}/reconcile`);
  await page.click(`a[href="/reconcile/${item.id}"]`);
  await page.waitForSelector("#reconcile[data-ready=true]");
  // The player: every camera painted at frame 0, the plots drawn, the SVG fallback hidden.
  await page.waitForSelector("#frame-readout[data-painted='0']", { timeout: 30_000 });
  const cams = await page.locator("#cameras canvas").count();
  assert.ok(cams >= 1);
  assert.equal(await page.locator("#cameras canvas[data-frame='0']").count(), cams, "every camera shows frame 0");
  await page.waitForSelector("#plots .uplot", { timeout: 15_000 });
  assert.equal(await page.isVisible("#lanes"), true);
  assert.equal(await page.isVisible("#lanes-fallback"), false);
  assert.match(await page.textContent("#episode-line") ?? "", /A annotator\s+·\s+B annotator2/);
  const list = page.locator("#diff-list li");
  assert.equal(await list.count(), 2);
  assert.match(await list.nth(0).textContent() ?? "", /stable grasp at 20: only B marks it/);
  assert.match(await list.nth(1).textContent() ?? "", /A at 30, B at 38, 8 frames apart/);
  const frame = async () => Number(await page.getAttribute("#frame-readout", "data-frame"));
  const lit = async () => page.locator("tr.jumped").getAttribute("id");

  // N: the first difference (B's extra stable grasp at 20), its row in the form lit.
  await page.focus("#lanes");
  await press(page, "n");
  assert.equal(await frame(), 20);
  assert.equal(await lit(), "row-events");
  assert.equal(await list.nth(0).getAttribute("aria-current"), "");
  await page.waitForSelector("#frame-readout[data-painted='20']", { timeout: 15_000 });
  // N again: the grasp|transport boundary, at A's 30; then there is no later one.
  await press(page, "n");
  assert.equal(await frame(), 30);
  assert.equal(await lit(), "row-segments");
  assert.equal(await page.getAttribute("#lanes", "data-current"), "1");
  // The viewport: the form beside the player scrolls on its own.
  await screenshot(page, "reconcile-player", { fullPage: false });
  await press(page, "n");
  assert.equal(await frame(), 30, "nothing after the last difference");
  assert.match(await page.textContent("#player-state") ?? "", /no later difference/);
  // P goes back to 20; a step off it and P again finds none earlier.
  await press(page, "p");
  assert.equal(await frame(), 20);
  assert.equal(await lit(), "row-events");
  await press(page, "ArrowLeft");
  assert.equal(await frame(), 19);
  await press(page, "p");
  assert.equal(await frame(), 19);
  // The list's frame buttons jump too, and the transport steps.
  await page.click("#diff-list li:nth-child(2) button.diff-jump");
  assert.equal(await frame(), 30);
  await page.click("#transport [data-cmd=fwd10]");
  assert.equal(await frame(), 40);

  // The decision: B's segments (the later cut), A's events, A's partial credit.
  await page.check("input[name=take_segments][value=b]");
  await page.check("input[name=take_events][value=a]");
  await page.check("input[name=take_score][value=a]");
  await page.fill("textarea[name=rationale]", "the gripper closes at 38; no stable grasp before it");
  await page.click("#resolve");
  await page.waitForURL(new RegExp(`/reconcile/${other.id}\\?notice=resolved$`));
  await page.waitForSelector("#reconcile[data-ready=true]");
  const done = (await items(page)).get(episodes[0]);
  assert.equal(done.status, "resolved");
  assert.deepEqual(done.final_record.segments.map((/** @type {any} */ s) => s.end_frame), [15, 38, 45, 60]);
  assert.deepEqual(done.final_record.events.map((/** @type {any} */ e) => e.type), ["first_contact", "release"]);
  assert.equal(done.final_record.score, 90);

  // The resolved item keeps the player beside the read-only decision.
  await page.goto(`${server.url}/reconcile/${item.id}`);
  await page.waitForSelector("#reconcile[data-ready=true]");
  await page.waitForSelector("#frame-readout[data-painted='0']", { timeout: 30_000 });
  await page.waitForSelector("#plots .uplot", { timeout: 15_000 });
  assert.equal(await page.locator("#resolve").count(), 0);
  assert.match(await page.textContent("#decision") ?? "", /Decided by reviewer/);
  await press(page, "n");
  assert.equal(await frame(), 20);
  assert.equal(await lit(), "row-events");
  await screenshot(page, "reconcile-player-resolved", { fullPage: false });
  assert.deepEqual(errors, []);
  await context.close();
});

test("a reviewer sends an annotation back; its annotator sees the comment on the queue and the page", async () => {
  const context = await browser.newContext({ viewport: { width: 1600, height: 1000 } });
  const page = await loginPage(server, context, "reviewer");
  const errors = watchErrors(page);
  const item = (await items(page)).get(episodes[1]);
  assert.equal(item.status, "open");
  await page.goto(`${server.url}/reconcile/${item.id}`);
  await page.waitForSelector("#reconcile[data-ready=true]");
  assert.equal(await page.locator("#diff-list li").count(), 0, "the marks agree; success does not");
  assert.equal(await page.locator("tr.differs th", { hasText: "Success" }).count(), 1);
  const comment = "the cube is lifted at frame 30 and lands on the tray: look at the grasp again";
  await page.selectOption("select[name=annotator]", "annotator2");
  await page.fill("textarea[name=comment]", comment);
  await page.click("#send-back-button");
  await page.waitForURL(/\/reconcile\?notice=sent_back$/);
  assert.match(await page.textContent(".alert.ok") ?? "", /Sent back/);
  assert.equal((await items(page)).get(episodes[1])?.status === "open", false, "the item closed");
  assert.deepEqual(errors, []);
  await context.close();

  const annotator = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  const mine = await loginPage(server, annotator, "annotator2");
  const mineErrors = watchErrors(mine);
  await mine.goto(`${server.url}${project}/queue`);
  const row = mine.locator("tr.returned");
  assert.equal(await row.count(), 1);
  assert.match(await row.locator(".returned-note").textContent() ?? "", new RegExp(comment));
  await row.locator("a").click();
  await mine.waitForSelector("#annotate[data-ready=true]");
  assert.equal(await mine.isVisible("#returned-note"), true);
  assert.equal(await mine.textContent("#returned-note"), `Sent back by reviewer: ${comment}`);
  assert.deepEqual(mineErrors, []);
  await annotator.close();
});
