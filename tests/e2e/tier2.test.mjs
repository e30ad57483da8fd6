// End-to-end tier 2: two annotators label the same episode in the browser (blind, each on their
// own page), they disagree on partial credit, and a reviewer reconciles it in the browser. The
// final record is then read through the API.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { startServer, launchBrowser, watchErrors, screenshot, loginPage } from "./harness.mjs";

/** @type {Awaited<ReturnType<typeof startServer>>} */
let server;
/** @type {import("playwright-core").Browser} */
let browser;

before(async () => {
  // One short episode: both annotators are handed the same one.
  server = await startServer(["--episodes", "1", "--seconds", "2"]);
  browser = await launchBrowser();
});

after(async () => {
  await browser?.close();
  await server?.stop();
});

/**
 * One annotator's whole job, by keyboard: segments, an event, the form, watching, submit.
 * @param {string} user
 * @param {boolean} low  give a low partial credit (the disagreement)
 */
async function annotate(user, low) {
  const context = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  const page = await loginPage(server, context, user);
  const errors = watchErrors(page);
  const project = await page.getAttribute("a:text('Demo pick-place')", "href");
  await page.goto(`${server.url}${project}/queue`);
  await page.click("#start-next");
  await page.waitForSelector("#annotate[data-ready=true]");
  const keys = async (/** @type {string[]} */ list) => {
    for (const k of list) await page.keyboard.press(k);
  };
  await keys(["Home", "1", "Shift+ArrowRight", "2", "Shift+ArrowRight", "3", "Shift+ArrowRight", "4"]);
  await keys(["Home", "Shift+ArrowRight", "ArrowRight", "ArrowRight", "c", "s", "p", low ? "Home" : "End", "Escape",
    "k", "End", "Escape", "d", "Home", "Escape", "i"]);
  await page.keyboard.type("pick up the small red cube and place it on the white tray");
  await keys(["Escape", "Home", " "]);
  await page.waitForSelector("#frame-readout[data-painted='59']", { timeout: 30_000 });
  await page.waitForFunction(() => performance.now() > 21_000, undefined, { timeout: 40_000 });
  await page.keyboard.press("Control+Enter");
  if (low) {
    // Success with partial credit 0 contradicts itself: the page asks, a second submit confirms.
    await page.waitForSelector("#submit-errors[data-confirm=true]");
    assert.match(await page.textContent("#submit-errors") ?? "", /Success with partial credit 0, a failure band: submit again/);
    await page.keyboard.press("Control+Enter");
  }
  await page.waitForSelector("#save-state[data-submitted=true]", { timeout: 15_000 });
  const url = page.url();
  assert.deepEqual(errors, [], `${user}: no console errors`);
  await context.close();
  return { project, assignment: Number((url.match(/(\d+)$/) ?? [])[1]) };
}

test("two annotators and a reviewer take an episode through tier 2 to a reconciled record", async () => {
  const [a, b] = await Promise.all([annotate("annotator", false), annotate("annotator2", true)]);
  assert.equal(a.project, b.project);
  assert.notEqual(a.assignment, b.assignment, "one assignment each, on the same episode");

  const context = await browser.newContext({ viewport: { width: 1300, height: 950 } });
  const page = await loginPage(server, context, "reviewer");
  const errors = watchErrors(page);
  await page.goto(`${server.url}${a.project}/reconcile`);
  const rows = page.locator("table.list tbody tr");
  assert.equal(await rows.count(), 1);
  assert.match(await rows.first().textContent() ?? "", /partial credit/);
  await rows.first().locator("a").click();
  await page.waitForURL(/\/reconcile\/\d+$/);
  const item = Number((page.url().match(/(\d+)$/) ?? [])[1]);
  assert.equal(await page.locator("table.compare tr.differs th", { hasText: "Partial credit" }).count(), 1);
  // Nothing is chosen for the reviewer: Save without a choice for the differing field is
  // refused by the form itself (the page stays), and the server would refuse it too.
  assert.equal(await page.locator("input[name=take_score]:checked").count(), 0);
  await page.fill("textarea[name=rationale]", "first try");
  await page.click("#resolve");
  assert.match(page.url(), /\/reconcile\/\d+$/);
  assert.equal(await page.locator("input[name=take_score]:invalid").count() > 0, true);
  await screenshot(page, "reconcile", { fullPage: false });
  // Edit the partial credit to 95, and say why.
  await page.check("input[name=take_score][value=edit]");
  await page.fill("input[name=edit_score]", "95");
  await page.fill("textarea[name=rationale]", "the cube ends centred on the tray: full credit");
  await page.fill("textarea[name=protocol_note]", "a cube touching the tray edge but inside counts as placed");
  await page.click("#resolve");
  await page.waitForURL(/\/reconcile\?notice=resolved$/);
  assert.match(await page.textContent(".alert.ok") ?? "", /final record is kept/);
  assert.match(await rows.first().textContent() ?? "", /resolved/);
  const projectId = Number((a.project ?? "").split("/").pop());
  const items = await (await page.request.get(`${server.url}/api/v1/reconciliation?project=${projectId}`)).json();
  const done = items.find((/** @type {any} */ i) => i.id === item);
  assert.equal(done.status, "resolved");
  assert.equal(done.final_record.score, 95);
  assert.equal(done.rationale, "the cube ends centred on the tray: full credit");
  assert.equal(done.annotations.length, 2);
  // The resolved item opens read-only with the decision: who, and why.
  await page.goto(`${server.url}/reconcile/${item}`);
  assert.match(await page.textContent("#decision") ?? "", /Decided by reviewer[\s\S]*full credit/);
  assert.equal(await page.locator("#resolve").count(), 0);
  assert.match(await page.textContent("#decision td.final >> nth=2") ?? "", /95/);
  // The player beside the decision: wait for its plots before the picture.
  await page.waitForSelector("#plots .uplot", { timeout: 15_000 });
  await screenshot(page, "reconcile-resolved", { fullPage: false });
  assert.deepEqual(errors, []);
  await context.close();
});
