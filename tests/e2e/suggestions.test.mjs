// End-to-end: the detectors' suggestions on the annotate page. A lead turns them on through the
// protocol page; the annotator's page draws them, `A` at a suggested event's frame marks that
// event at exactly the frame the API suggested (the autosaved draft says so), Ctrl+Z takes it
// back, Shift+A accepts all, the outcome hint sets the outcome. With the flag off again the
// page shows nothing and the API refuses (tier 2 blind).
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { startServer, launchBrowser, watchErrors, screenshot, press, loginPage } from "./harness.mjs";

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
 * Sets the protocol's suggestions checkbox on the protocol page and saves a new version.
 * @param {import("playwright-core").Page} lead
 * @param {number} project
 * @param {boolean} on
 */
async function setFlag(lead, project, on) {
  await lead.goto(`${server.url}/projects/${project}/protocol`);
  await lead.setChecked("#suggestions-flag", on);
  await lead.click("#save-protocol");
  await lead.waitForSelector("p.alert.ok:text('Saved as version')");
  assert.equal(await lead.isChecked("#suggestions-flag"), on, "the saved version shows the flag");
}

/**
 * Waits until the background detectors have run on every episode of the project.
 * @param {import("playwright-core").Page} lead
 * @param {number} project
 */
async function detected(lead, project) {
  const list = await (await lead.request.get(`${server.url}/api/v1/projects/${project}/episodes`)).json();
  for (const e of list.episodes) {
    for (let i = 0; ; i++) {
      const r = await (await lead.request.get(`${server.url}/api/v1/episodes/${e.id}/prelabels`)).json();
      if (r.prelabels.some((/** @type {any} */ p) => p.source === "cairn.success")) break;
      assert.ok(i < 120, `the detectors ran on episode ${e.id}`);
      await new Promise((r) => setTimeout(r, 500));
    }
  }
}

test("suggestions shown only when the protocol says so; A accepts at the suggested frame", async () => {
  const leadContext = await browser.newContext();
  const lead = await loginPage(server, leadContext, "lead");
  const projects = await (await lead.request.get(`${server.url}/api/v1/projects`)).json();
  const project = projects.find((/** @type {any} */ p) => p.name === "Demo pick-place").id;
  await detected(lead, project);
  await setFlag(lead, project, true);
  await screenshot(lead, "protocol-suggestions");

  const context = await browser.newContext({ viewport: { width: 1440, height: 1000 } });
  const page = await loginPage(server, context, "annotator");
  const errors = watchErrors(page);
  await page.goto(`${server.url}/projects/${project}/queue`);
  await page.click("#start-next");
  await page.waitForURL(/\/annotate\/\d+$/);
  const assignment = Number((page.url().match(/(\d+)$/) ?? [])[1]);
  await page.waitForSelector("#annotate[data-ready=true]");
  const api = await page.request.get(`${server.url}/api/v1/assignments/${assignment}/suggestions`);
  assert.equal(api.status(), 200);
  const body = await api.json();
  assert.ok(body.events.length > 0, `the demo episode has suggested events: ${JSON.stringify(body)}`);
  await page.waitForSelector("#annotate[data-suggestions]");
  const shown = body.events.length + body.segments.length;
  assert.equal(await page.getAttribute("#annotate", "data-suggestions"), String(shown));
  assert.equal(await page.isVisible("#suggestions"), true);
  assert.equal(await page.locator("#suggestion-list li.pending").count(), shown);

  // The release, at its suggested frame: the nearest suggestion there is that event.
  const release = body.events.find((/** @type {any} */ e) => e.type === "release") ?? body.events[0];
  await press(page, "f");
  await page.keyboard.type(String(release.frame));
  await press(page, "Enter");
  await page.waitForSelector(`#frame-readout[data-frame="${release.frame}"]`);
  await screenshot(page, "annotate-suggestions");
  await press(page, "a");
  const label = `${release.type.replace("_", " ")} @ ${release.frame}`;
  assert.deepEqual(await page.locator("#event-list li button:first-child").allTextContents(), [label]);
  assert.match(await page.textContent("#key-hint") ?? "", /accepted: /);
  await page.waitForFunction(() =>
    document.getElementById("save-state")?.dataset.rev === document.getElementById("annotate")?.dataset.rev);
  const draft = (await (await page.request.get(`${server.url}/api/v1/assignments/${assignment}`)).json()).draft;
  assert.deepEqual(draft.events, [{ type: release.type, frame: release.frame, arm: null }], "the suggested frame, stored");

  // Undo takes it back; Shift+A accepts every suggestion, as the annotator's own marks.
  await press(page, "Control+z");
  assert.equal(await page.locator("#event-list li").count(), 0);
  await press(page, "Shift+A");
  assert.equal(await page.locator("#event-list li").count(), body.events.length);
  assert.equal(await page.locator("#segment-list li").count(), body.segments.length);
  assert.equal(await page.locator("#suggestion-list li.pending").count(), 0);
  const starts = await page.locator("#segment-list li button:first-child").allTextContents();
  assert.deepEqual(starts.map((t) => Number((t.match(/\[(\d+),/) ?? [])[1])),
    body.segments.map((/** @type {any} */ s) => s.start_frame));
  if (body.success) {
    await page.click("#accept-success");
    assert.equal(await page.isChecked(`input[name=success][value="${body.success.success}"]`), true);
  }
  await screenshot(page, "annotate-suggestions-accepted");
  assert.deepEqual(errors, []);

  // Off again: the page draws nothing and the API refuses.
  await setFlag(lead, project, false);
  await page.reload();
  await page.waitForSelector("#annotate[data-ready=true]");
  assert.equal(await page.isVisible("#suggestions"), false);
  assert.equal(await page.getAttribute("#annotate", "data-suggestions"), null);
  const refused = await page.request.get(`${server.url}/api/v1/assignments/${assignment}/suggestions`);
  assert.equal(refused.status(), 403);
  assert.deepEqual(errors, []);
  await context.close();
  await leadContext.close();
});
