// End-to-end flag and skip: an annotator who cannot label an episode flags it with a reason
// from the annotate page and lands on the queue; a lead finds it on the flagged-episodes page
// with the reason and returns it to the pool.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { startServer, launchBrowser, watchErrors, screenshot, loginPage } from "./harness.mjs";

/** @type {Awaited<ReturnType<typeof startServer>>} */
let server;
/** @type {import("playwright-core").Browser} */
let browser;

before(async () => {
  server = await startServer(["--episodes", "2", "--seconds", "2"]);
  browser = await launchBrowser();
});

after(async () => {
  await browser?.close();
  await server?.stop();
});

test("an annotator flags and skips an episode; a lead sees why and returns it", async () => {
  const context = await browser.newContext({ viewport: { width: 1600, height: 1000 } });
  const page = await loginPage(server, context, "annotator");
  const errors = watchErrors(page);
  const project = await page.getAttribute("a:text('Demo pick-place')", "href");
  await page.goto(`${server.url}${project}/queue`);
  await page.click("#start-next");
  await page.waitForSelector("#annotate[data-ready=true]");
  const episode = await page.getAttribute("#annotate", "data-episode");
  await page.click("#skip-open");
  // A blank reason is refused by the form; Ctrl+Enter in the dialog does not submit the annotation.
  await page.click("#skip-confirm");
  assert.equal(await page.locator("#skip-dialog[open]").count(), 1);
  await page.fill("#skip-dialog textarea[name=reason]", "the wrist camera is black from frame 10");
  await page.keyboard.press("Control+Enter");
  assert.notEqual(await page.getAttribute("#save-state", "data-submitted"), "true");
  await screenshot(page, "annotate-skip");
  await page.click("#skip-confirm");
  await page.waitForURL(/\/queue\?notice=skipped$/);
  assert.match(await page.textContent(".alert.ok") ?? "", /Flagged and skipped/);
  assert.deepEqual(errors, []);
  await context.close();

  const leadContext = await browser.newContext({ viewport: { width: 1300, height: 800 } });
  const lead = await loginPage(server, leadContext, "lead");
  const leadErrors = watchErrors(lead);
  await lead.goto(`${server.url}${project}`);
  await lead.click("#open-skipped");
  const rows = lead.locator("#skipped tbody tr");
  assert.equal(await rows.count(), 1);
  const row = await rows.first().textContent() ?? "";
  assert.match(row, /annotator/);
  assert.match(row, /the wrist camera is black from frame 10/);
  await screenshot(lead, "skipped");
  await rows.first().locator("button").click();
  await lead.waitForURL(/\/skipped\?notice=returned$/);
  assert.equal(await lead.locator("#skipped-empty").count(), 1);
  const projectId = Number((project ?? "").split("/").pop());
  const left = await (await lead.request.get(`${server.url}/api/v1/projects/${projectId}/skipped`)).json();
  assert.deepEqual(left, []);
  assert.ok(episode);
  assert.deepEqual(leadErrors, []);
  await leadContext.close();
});
