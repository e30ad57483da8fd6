// End-to-end export: a lead opens the dashboard of the simulated-agreement demo project,
// reads each batch's readiness (the halted batch says so), exports the ready batches as
// LeRobot v3.0 from the form, waits for the job on the dashboard's list, downloads the
// archive and checks it holds the manifest and the dataset. No console errors (a CSP
// violation is one).
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { mkdtempSync, readFileSync, readdirSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { startServer, launchBrowser, watchErrors, screenshot, loginPage } from "./harness.mjs";

/** @type {Awaited<ReturnType<typeof startServer>>} */
let server;
/** @type {import("playwright-core").Browser} */
let browser;

before(async () => {
  server = await startServer(["--episodes", "12", "--seconds", "1", "--cameras", "1"]);
  browser = await launchBrowser();
});

after(async () => {
  await browser?.close();
  await server?.stop();
});

test("a lead exports the ready batches from the dashboard and downloads the archive", async () => {
  const context = await browser.newContext({ viewport: { width: 1400, height: 950 }, acceptDownloads: true });
  const page = await loginPage(server, context, "lead");
  const errors = watchErrors(page);
  await page.click("a:text('Demo agreement (simulated)')");
  await page.click("#open-dashboard");
  const ready = (/** @type {string} */ batch) => page.textContent(`table.readiness tr[data-batch='${batch}'] .state`);
  assert.equal(await ready("demo-c"), "halted");
  const readyBatches = [];
  for (const b of ["demo-a", "demo-b"]) {
    if ((await ready(b)) === "ready to export") readyBatches.push(b);
  }
  assert.ok(readyBatches.length > 0, "the simulated project has a ready batch");

  await page.selectOption("form.export-form select[name=format]", "lerobot");
  await page.click("form.export-form button:text('Export')");
  await page.waitForURL(/\/dashboard#exports$/);
  const row = page.locator("table.exports tbody tr").first();
  for (let i = 0; i < 240; i++) {
    const s = await row.locator(".state").textContent();
    if (s !== "running") break;
    await page.waitForTimeout(500);
    await page.reload();
  }
  assert.equal(await row.locator(".state").textContent(), "done", (await row.textContent()) ?? "");
  assert.match((await row.textContent()) ?? "", /\d+ exported, \d+ excluded/);
  await screenshot(page, "dashboard-export");

  const [download] = await Promise.all([page.waitForEvent("download"), row.locator("a:text('archive (.tar)')").click()]);
  const dir = mkdtempSync(join(tmpdir(), "cairn-export-e2e-"));
  const tar = join(dir, download.suggestedFilename());
  await download.saveAs(tar);
  assert.match(download.suggestedFilename(), /^cairn-export-\d+-lerobot\.tar$/);
  execFileSync("tar", ["-xf", tar, "-C", dir]);
  const top = join(dir, download.suggestedFilename().replace(/\.tar$/, ""));
  const manifest = JSON.parse(readFileSync(join(top, "manifest.json"), "utf8"));
  assert.equal(manifest.created_by, "lead");
  assert.equal(manifest.options.format, "lerobot");
  assert.ok(manifest.episodes.length > 0);
  assert.ok(manifest.episodes.every((/** @type {{batch: string}} */ e) => readyBatches.includes(e.batch)));
  assert.ok(manifest.excluded.some((/** @type {{reason: string}} */ e) => e.reason === "batch_halted"));
  assert.ok(readdirSync(join(top, "meta")).includes("info.json"));
  const info = JSON.parse(readFileSync(join(top, "meta", "info.json"), "utf8"));
  assert.equal(info.total_episodes, manifest.episodes.length);
  assert.deepEqual(errors, []);
});
