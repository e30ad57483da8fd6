// End-to-end halting: the simulated-agreement demo project has a batch whose success
// agreement is below the reconcile threshold, so it is halted. The lead sees it on the
// dashboard, is sent to revise the protocol first (a refused save marks the field), saves a
// revision, and re-opens the batch with a note; a reviewer adds an edge-case note. Every page
// is checked for console errors (a CSP violation is one).
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { startServer, launchBrowser, watchErrors, screenshot, loginPage } from "./harness.mjs";

/** @type {Awaited<ReturnType<typeof startServer>>} */
let server;
/** @type {import("playwright-core").Browser} */
let browser;

before(async () => {
  // Four episodes per batch: enough for the simulated project to halt its third batch.
  server = await startServer(["--episodes", "12", "--seconds", "1", "--cameras", "1"]);
  browser = await launchBrowser();
});

after(async () => {
  await browser?.close();
  await server?.stop();
});

/** @param {string} user */
async function login(user) {
  const context = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  return loginPage(server, context, user);
}

test("a lead re-opens a halted batch under a protocol revision", async () => {
  const page = await login("lead");
  const errors = watchErrors(page);
  await page.click("a:text('Demo agreement (simulated)')");
  await page.click("#open-dashboard");
  const state = (/** @type {string} */ batch) =>
    page.textContent(`table.agreement tr:has(th:text-is('${batch}')) .state`);
  assert.equal(await state("demo-a"), "open");
  assert.equal(await state("demo-c"), "halted");
  const hold = page.locator("li.hold[data-batch='demo-c']");
  assert.match((await hold.textContent()) ?? "", /halted .* under protocol v2: success: cohen_kappa 0\.200 < 0\.6 over 4 episodes/);
  // Agreement over time: a line per batch and type with two or more points.
  assert.ok((await page.locator("table.agreement svg.spark").count()) >= 6);
  await screenshot(page, "dashboard-halted");

  // No revision yet: the dashboard sends the lead to the protocol page.
  await hold.locator("a:text('Revise the protocol')").click();
  await page.waitForURL(/\/protocol$/);
  assert.equal(await page.textContent("h1"), "Protocol v2");
  await screenshot(page, "protocol");
  // A refused save keeps the typed values and marks the field.
  await page.fill("input[name='thresholds.reconcile']", "0.95");
  await page.fill("input[name='expected_secs.max']", "90");
  await page.click("#save-protocol");
  assert.match((await page.textContent("#form-error")) ?? "", /thresholds\.reconcile: must not be above thresholds\.ship/);
  assert.equal(await page.getAttribute("input[name='thresholds.reconcile']", "aria-invalid"), "true");
  assert.equal(await page.inputValue("input[name='expected_secs.max']"), "90");
  await screenshot(page, "protocol-refused");
  await page.fill("input[name='thresholds.reconcile']", "0.6");
  await page.fill("textarea[name='vocabulary.objects']", "cube: block, box\ntray");
  await page.click("#save-protocol");
  assert.match((await page.textContent(".alert.ok")) ?? "", /Saved as version 3/);
  assert.equal(await page.textContent("h1"), "Protocol v3");
  assert.equal(await page.inputValue("input[name='expected_secs.max']"), "90");

  // Now the dashboard offers the re-open form.
  await page.goto(page.url().replace(/protocol$/, "dashboard"));
  await hold.locator("textarea[name=note]").fill("retried grasps that end with the cube on the tray count as success");
  await hold.locator("button:text('Re-open under protocol v3')").click();
  await page.waitForURL(/\/dashboard$/);
  assert.equal(await state("demo-c"), "re-opened");
  assert.match((await hold.textContent()) ?? "", /re-opened .* under protocol v3: retried grasps/);
  assert.equal(await hold.locator("form").count(), 0);
  await screenshot(page, "dashboard-reopened");

  // The episode checks' thresholds are on the form with their current values; a save keeps
  // what was typed, and a bad one is refused naming the field.
  await page.goto(page.url().replace(/dashboard$/, "protocol"));
  assert.equal(await page.inputValue("input[name='checks.clock_slop_ms']"), "50");
  assert.equal(await page.inputValue("input[name='checks.joint_margin_rad']"), "0.1");
  await page.fill("input[name='checks.clock_slop_ms']", "10");
  await page.fill("input[name='checks.blur_frames']", "4");
  await page.click("#save-protocol");
  assert.match((await page.textContent(".alert.ok")) ?? "", /Saved as version 4/);
  assert.equal(await page.inputValue("input[name='checks.clock_slop_ms']"), "10");
  assert.equal(await page.inputValue("input[name='checks.blur_frames']"), "4");
  assert.equal(await page.inputValue("input[name='expected_secs.max']"), "90", "the rest kept");
  await page.fill("input[name='checks.blur_ratio']", "2");
  await page.click("#save-protocol");
  assert.match((await page.textContent("#form-error")) ?? "", /checks\.blur_ratio: is a share: between 0 and 1/);
  assert.equal(await page.getAttribute("input[name='checks.blur_ratio']", "aria-invalid"), "true");
  await page.locator("#checks").scrollIntoViewIfNeeded();
  await screenshot(page, "protocol-checks", { fullPage: false });
  // The refused saves answered 422 on purpose; Chromium logs every 4xx document as an error.
  assert.deepEqual(errors.filter((e) => !e.includes("status of 422")), []);
});

test("a reviewer reads the protocol and notes an edge case", async () => {
  const page = await login("reviewer");
  const errors = watchErrors(page);
  await page.click("a:text('Demo pick-place')");
  await page.click("#open-protocol");
  assert.equal(await page.locator("#save-protocol").count(), 0, "only leads edit");
  assert.ok(await page.locator("fieldset[disabled]").count());
  await page.fill("form.note-form input[name=text]", "a cube knocked over but upright at the end counts as success");
  await page.click("form.note-form button");
  await page.waitForURL(/\/protocol#versions$/);
  assert.match((await page.textContent("ol.versions")) ?? "", /a cube knocked over but upright at the end counts as success — reviewer/);
  assert.deepEqual(errors, []);
});
