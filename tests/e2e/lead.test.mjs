// End-to-end for admins and leads in the browser: an admin creates a project and adds episodes
// (an upload of several files with a result per file, an import from the server's folder, a
// rosbag2 folder split into three .mcap files uploaded through the folder picker), a
// batch review bulk-approves pre-labels and excludes an episode, and the episode browser's
// filters, sorting and counts agree with each other.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { cpSync, mkdtempSync, readdirSync, writeFileSync } from "node:fs";
import { join, resolve } from "node:path";
import { startServer, launchBrowser, watchErrors, screenshot, loginPage } from "./harness.mjs";

/** @type {Awaited<ReturnType<typeof startServer>>} */
let server;
/** @type {import("playwright-core").Browser} */
let browser;

before(async () => {
  server = await startServer(["--episodes", "6", "--seconds", "2"], {
    config: (dir) => `import_roots = [${JSON.stringify(join(dir, "demo-episodes"))}]\n`,
  });
  browser = await launchBrowser();
});

after(async () => {
  await browser?.close();
  await server?.stop();
});

/** @type {string} */
let projectPath = "";
/** @type {number[]} */
let uploaded = [];

/**
 * The rows of a file list: [state, result text, episode id].
 * @param {import("playwright-core").Page} page
 * @param {string} list
 */
async function fileRows(page, list) {
  return page.$$eval(`#${list} li`, (lis) =>
    lis.map((li) => [/** @type {HTMLElement} */ (li).dataset.state, li.querySelector(".result")?.textContent ?? "",
      Number(/** @type {HTMLElement} */ (li).dataset.episode ?? 0)]));
}

test("an admin creates a project, uploads files with a result each, and imports a server folder", async () => {
  const context = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  const page = await loginPage(server, context, "admin");
  const errors = watchErrors(page);
  await page.fill("form[action='/projects'] input[name=name]", "Field trial");
  await page.click("form[action='/projects'] button[type=submit]");
  await page.waitForURL(/\/projects\/\d+$/);
  projectPath = new URL(page.url()).pathname;
  await page.click("#open-upload");
  await page.waitForURL(/\/upload$/);
  await page.fill("#batch", "trial-1");
  const bad = join(server.dataDir, "notes.hdf5");
  writeFileSync(bad, "these are notes, not an episode\n");
  const demo = join(server.dataDir, "demo-episodes");
  const first = (/** @type {string} */ batch) => join(demo, batch, readdirSync(join(demo, batch)).sort()[0]);
  await page.setInputFiles("#files", [first("demo-a"), bad, first("demo-b")]);
  await page.click("#upload-start");
  await page.waitForSelector("#upload-summary[data-done=true]", { timeout: 60_000 });
  const rows = await fileRows(page, "upload-list");
  assert.deepEqual(rows.map((r) => r[0]), ["ingested", "failed", "ingested"]);
  assert.match(rows[1][1], /^refused: .*is not an HDF5 file/);
  assert.ok(rows[0][2] > 0 && rows[2][2] > 0 && rows[0][2] !== rows[2][2], "two new episodes");
  uploaded = [rows[0][2], rows[2][2]];
  assert.deepEqual(await page.$$eval("#upload-list progress", (bars) => bars.map((b) => /** @type {HTMLProgressElement} */ (b).value)), [1, 1, 1]);
  assert.equal(await page.textContent("#upload-summary"), "3 of 3 done: 2 new, 0 already present, 1 refused.");
  await screenshot(page, "upload");

  // The whole demo folder: the two uploaded files are recognised by content, the rest is new.
  await page.fill("#import-path", demo);
  await page.click("#import-start");
  await page.waitForSelector("#import-status[data-done=true]", { timeout: 60_000 });
  assert.equal(await page.textContent("#import-status"), "4 new, 2 already present, 0 refused.");
  const imported = await fileRows(page, "import-list");
  assert.equal(imported.filter((r) => r[0] === "ingested").length, 4);
  assert.deepEqual(imported.filter((r) => r[0] === "already_present").map((r) => r[2]).sort(), [...uploaded].sort());
  // Outside the roots: refused with the reason, nothing listed.
  await page.fill("#import-path", "/etc");
  await page.click("#import-start");
  await page.waitForSelector("#import-status[data-done=error]");
  assert.match(await page.textContent("#import-status") ?? "", /^Not imported: /);
  assert.deepEqual(errors.filter((e) => !/status of 4\d\d/.test(e)), [], "no console errors besides the refusals");
  await context.close();
});

test("a rosbag2 folder split into three .mcap files, chosen with the folder picker, is one episode", async () => {
  const context = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  const page = await loginPage(server, context, "admin");
  const errors = watchErrors(page);
  // A project of its own, so that the other tests' counts stay as they are.
  const bags = await page.evaluate(async () => (await fetch("/api/v1/projects", {
    method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ name: "Bags", task_type: "bimanual" }),
  })).json());
  await page.goto(`${server.url}/projects/${bags.id}/upload`);
  // The fixture folder under another name: the upload names it by the chosen folder.
  const bag = join(mkdtempSync(join(server.dataDir, "pick-")), "run_7");
  cpSync(resolve(import.meta.dirname, "..", "fixtures", "ros2_split"), bag, { recursive: true });
  await page.setInputFiles("#folder", bag);
  assert.equal(await page.$eval("#folder", (i) => /** @type {HTMLInputElement} */ (i).files?.length), 4);
  await page.click("#upload-start");
  await page.waitForSelector("#upload-summary[data-done=true]", { timeout: 120_000 });
  const rows = await fileRows(page, "upload-list");
  assert.equal(rows.length, 1, "one request for the folder");
  assert.equal(rows[0][0], "ingested", String(rows[0][1]));
  assert.match(await page.textContent("#upload-list li .name") ?? "", /^run_7\/$/);
  const episode = await page.evaluate(async (id) => (await fetch(`/api/v1/episodes/${id}`)).json(), rows[0][2]);
  assert.equal(episode.source_name, "run_7");
  assert.equal(episode.format, "ros2_mcap");
  assert.equal(episode.frame_count, 20, "make_mcap.py's bag: 20 frames of the reference camera");
  await screenshot(page, "upload-folder");
  assert.deepEqual(errors, []);
  await context.close();
});

test("a batch review bulk-approves pre-labels and excludes an episode with a reason", async () => {
  assert.ok(projectPath, "the first test made the project");
  const context = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  const page = await loginPage(server, context, "admin");
  const errors = watchErrors(page);
  const project = projectPath.split("/").pop();
  const stored = await page.evaluate(async ({ project, ids }) => {
    const r = await fetch(`/api/v1/projects/${project}/prelabels`, {
      method: "POST", headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ source: "vlm", labels: [
        { episode_id: ids[0], success: true, confidence: 0.91 }, { episode_id: ids[1], success: false, confidence: 0.55 }] }),
    });
    return (await r.json()).stored;
  }, { project, ids: uploaded });
  assert.equal(stored, 2);
  // The background detectors' success calls are pre-labels too: wait until they ran on the
  // batch (the demo's three other picks get a judged call; its drop's is not judged).
  const ids = (await (await page.request.get(`${server.url}/api/v1/projects/${project}/episodes?batch=trial-1`)).json())
    .episodes.map((/** @type {any} */ e) => e.id);
  for (const id of ids) {
    for (let i = 0; ; i++) {
      const r = await (await page.request.get(`${server.url}/api/v1/episodes/${id}/prelabels`)).json();
      if (r.prelabels.some((/** @type {any} */ p) => p.source === "cairn.success")) break;
      assert.ok(i < 120, `the detectors ran on episode ${id}`);
      await new Promise((done) => setTimeout(done, 500));
    }
  }
  await page.goto(`${server.url}${projectPath}`);
  await page.click("a[aria-label='Review batch trial-1']");
  await page.waitForSelector("#review");
  assert.equal(await page.locator("#review tbody tr").count(), 6);
  assert.equal(await page.textContent(`#review tr[data-episode='${uploaded[0]}'] .prelabel`), "vlm: success, 0.91");
  await page.check("input[data-select-all=episode]");
  assert.equal(await page.locator("input[name=episode]:checked").count(), 6, "select all checks every row");
  await page.click("#bulk-approve");
  await page.waitForSelector("#bulk-notice");
  const notice = await page.textContent("#bulk-notice") ?? "";
  assert.match(notice, /5 episodes accepted on their pre-labels\./, "the two imported and three detector calls");
  assert.match(notice, /: no pre-label to accept/);
  for (const id of uploaded) {
    assert.equal(await page.textContent(`#review tr[data-episode='${id}'] .route`), "accepted (tier 1)");
  }
  const other = Number(await page.$eval("#review tbody tr:has(.prelabel:empty)", (tr) => /** @type {HTMLElement} */ (tr).dataset.episode));
  await page.check(`input[name=episode][value='${other}']`);
  await page.click("#bulk-exclude");
  await page.waitForSelector("#bulk-error");
  assert.match(await page.textContent("#bulk-error") ?? "", /say why the episodes are excluded/);
  assert.ok(await page.isChecked(`input[name=episode][value='${other}']`), "the selection survives the refusal");
  await page.fill("textarea[name=reason]", "operator left the frame");
  await page.click("#bulk-exclude");
  await page.waitForSelector("#bulk-notice");
  assert.match(await page.textContent("#bulk-notice") ?? "", /1 episode excluded\./);
  // Its other flags (the episode checks') follow the exclusion.
  assert.match(await page.textContent(`#review tr[data-episode='${other}'] .flags`) ?? "", /^excluded by admin: operator left the frame/);
  await screenshot(page, "batch-review");
  assert.deepEqual(errors.filter((e) => !/status of 422/.test(e)), [], "no console errors besides the refused exclusion");
  await context.close();
});

test("the episode browser's filters, counts and sorting agree", async () => {
  const context = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  const page = await loginPage(server, context, "lead");
  const errors = watchErrors(page);
  const project = await page.getAttribute("a:text('Demo agreement (simulated)')", "href");
  await page.goto(`${server.url}${project}`);
  await page.click("#open-episodes");
  await page.waitForSelector("#episodes");
  const count = async () => {
    const m = (await page.textContent("#browse-count"))?.match(/^(\d+) of (\d+)/) ?? [];
    return [Number(m[1]), Number(m[2])];
  };
  const [shown, all] = await count();
  assert.ok(all >= 3 && shown === all, `${shown} of ${all}`);
  // Each state filter through the form; together they are every episode exactly once.
  let sum = 0;
  for (const state of ["unassigned", "in_progress", "submitted", "reconciled", "exported"]) {
    await page.selectOption("select[name=state]", state);
    await page.click("#filters button[type=submit]");
    await page.waitForURL(new RegExp(`state=${state}`));
    sum += (await count())[0];
    if ((await count())[0] > 0) {
      const label = state.replace("_", " ");
      assert.deepEqual([...new Set(await page.$$eval("#episodes td .state", (els) => els.map((e) => e.textContent)))], [label]);
    }
  }
  assert.equal(sum, all, "the states partition the episodes");
  await page.selectOption("select[name=state]", "");
  await page.selectOption("select[name=outcome]", "failure");
  await page.click("#filters button[type=submit]");
  await page.waitForURL(/outcome=failure/);
  const failures = (await count())[0];
  assert.ok(failures > 0 && failures < all, `${failures} failures of ${all}`);
  assert.deepEqual([...new Set(await page.$$eval("#episodes td.outcome", (els) => els.map((e) => e.textContent)))], ["failure"]);
  // Sorting by source name, then the other way (byte order, as the server sorts).
  await page.selectOption("select[name=outcome]", "");
  await page.click("#filters button[type=submit]");
  await page.click("#episodes th a:text('Source')");
  await page.waitForSelector("#episodes th[aria-sort=ascending]");
  const names = async () => page.$$eval("#episodes tbody tr td:nth-child(2)", (tds) => tds.map((td) => td.textContent ?? ""));
  const up = await names();
  assert.ok(up.length === all && new Set(up).size === all, "every episode, each once");
  assert.deepEqual(up, [...up].sort());
  await page.click("#episodes th a:text('Source')");
  await page.waitForSelector("#episodes th[aria-sort=descending]");
  assert.deepEqual(await names(), [...up].reverse());
  await screenshot(page, "episode-browser");

  // A row opens the episode read-only: the player paints, N jumps to the first difference
  // the page lists.
  await page.goto(`${server.url}${project}/episodes?disagreement=open`);
  assert.ok((await count())[0] > 0, "the demo has open items");
  await page.click("#episodes tbody tr:first-child td:nth-child(2) a");
  await page.waitForSelector("#episode[data-ready=true]");
  await page.waitForSelector("#frame-readout[data-painted='0']", { timeout: 30_000 });
  assert.equal(await page.locator("#labels thead th").count(), 3, "a column per annotation after the field names");
  const first = Number((await page.textContent("#diff-list li:first-child .diff-jump"))?.match(/\d+/)?.[0]);
  await page.keyboard.press("n");
  await page.waitForSelector(`#frame-readout[data-frame='${first}']`);
  assert.match(await page.textContent("#player-state") ?? "", /^difference 1 of \d+: /);
  await page.waitForSelector(`#frame-readout[data-painted='${first}']`, { timeout: 30_000 });
  await screenshot(page, "episode", { fullPage: false });
  assert.deepEqual(errors, []);
  await context.close();
});

test("the episode checks flag an uploaded file with injected faults; the browser and the episode page show them", async () => {
  assert.ok(projectPath, "the first test made the project");
  const context = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  const page = await loginPage(server, context, "admin");
  const errors = watchErrors(page);
  const project = projectPath.split("/").pop();
  await page.goto(`${server.url}${projectPath}/upload`);
  await page.fill("#batch", "faults");
  await page.setInputFiles("#files", [join(import.meta.dirname, "..", "fixtures", "faults.hdf5")]);
  await page.click("#upload-start");
  await page.waitForSelector("#upload-summary[data-done=true]", { timeout: 60_000 });
  const id = (await fileRows(page, "upload-list"))[0][2];
  assert.ok(id > 0, "ingested");
  // The server's background worker checks it.
  /** @type {any[]} */
  let flags = [];
  for (let i = 0; i < 100 && flags.length === 0; i++) {
    flags = await page.evaluate(async (e) => (await (await fetch(`/api/v1/episodes/${e}/flags`)).json()).flags, id);
    if (flags.length === 0) await page.waitForTimeout(200);
  }
  assert.deepEqual(flags.filter((f) => f.code === "dropped_frames").map((f) => f.value), [1, 2, 3]);
  await page.goto(`${server.url}/projects/${project}/episodes?check=dropped_frames`);
  assert.deepEqual(await page.$$eval("#episodes tbody tr", (trs) => trs.map((tr) => Number(/** @type {HTMLElement} */ (tr).dataset.episode))), [id]);
  assert.match(await page.textContent(`#episodes tr[data-episode='${id}'] .flags`) ?? "", /dropped frames ×3/);
  await page.click(`#episodes tr[data-episode='${id}'] td:nth-child(2) a`);
  await page.waitForSelector("#episode[data-ready=true]");
  assert.ok((await page.locator(".flag-line").allTextContents()).some((t) => /dropped frames ×3/.test(t)));
  assert.deepEqual(errors, []);
  await context.close();
});

test("the dashboard shows the correction rate of an imported source and the detectors' evaluation", async () => {
  const context = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  const page = await loginPage(server, context, "admin");
  const errors = watchErrors(page);
  /** @type {{id: number, name: string}[]} */
  const projects = await page.evaluate(async () => (await fetch("/api/v1/projects")).json());
  const demo = projects.find((p) => p.name === "Demo agreement (simulated)");
  assert.ok(demo, `the demo project in ${JSON.stringify(projects.map((p) => p.name))}`);
  // The episodes in the reviewers' queue, with both simulated annotators' records.
  /** @type {{episode_id: number, status: string, annotations: {record: {success: boolean}}[]}[]} */
  const queue = await page.evaluate(async (p) => (await fetch(`/api/v1/reconciliation?project=${p}`)).json(), demo.id);
  const items = queue.filter((it) => it.status === "open");
  assert.ok(items.length > 0, "the demo has items");
  // A classifier's success calls: the first episode's call is the opposite of its first
  // annotation, the others agree with theirs; every annotation whose success differs from its
  // episode's call is a correction.
  const calls = items.map((it, i) => (i === 0) !== it.annotations[0].record.success);
  const compared = items.reduce((n, it) => n + it.annotations.length, 0);
  const corrected = items.reduce((n, it, i) => n + it.annotations.filter((a) => a.record.success !== calls[i]).length, 0);
  assert.ok(corrected >= 1);
  const status = await page.evaluate(async ({ p, labels }) => (await fetch(`/api/v1/projects/${p}/prelabels`, {
    method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ source: "e2e-classifier", labels }),
  })).status, { p: demo.id, labels: items.map((it, i) => ({ episode_id: it.episode_id, success: calls[i], confidence: 0.7 })) });
  assert.equal(status, 200);
  // The server's detectors run in the background; give them a moment so the card shows them too.
  for (let i = 0; i < 60; i++) {
    const c = await page.evaluate(async (p) => (await (await fetch(`/api/v1/projects/${p}/corrections`)).json()), demo.id);
    if (c.sources.some((/** @type {{source: string}} */ s) => s.source.startsWith("cairn."))) break;
    await page.waitForTimeout(500);
  }
  await page.goto(`${server.url}/projects/${demo.id}/dashboard`);
  const row = page.locator("#corrections tr[data-source='e2e-classifier'][data-batch='all batches']");
  const cells = await row.locator("td").allTextContents();
  // Version, batch, compared, corrected, rate, differences, reading. An imported source has
  // no detector version; the built-in detectors' rows carry theirs.
  assert.equal(cells[0], "–", `version: ${cells}`);
  assert.equal(Number(cells[2]), compared, `compared: ${cells}`);
  assert.equal(Number(cells[3]), corrected, `corrected: ${cells}`);
  const rate = 100 * corrected / compared;
  const shown = Number((cells[4] ?? "").replace("%", ""));
  assert.ok(Math.abs(shown - rate) <= 0.5, `rate ${cells[4]} for ${corrected}/${compared}`);
  const reading = rate > 20 ? "the automation needs work" : rate < 10 ? "review can be sampled" : "keep reviewing every episode";
  assert.match(cells[6] ?? "", new RegExp(reading));
  assert.match(cells[5] ?? "", new RegExp(`^${corrected} success(es)? flipped$`));
  const versions = await page.locator("#corrections tr[data-source^='cairn.']").evaluateAll(
    (rows) => rows.map((r) => r.getAttribute("data-version")));
  for (const v of versions) assert.match(v ?? "", /^v\d+$/, `a built-in detector's row names its version: ${versions}`);
  const facts = await page.locator("#evaluation dt").allTextContents();
  assert.deepEqual(facts, ["Contact events within ±5 frames", "Phase boundaries within ±3 frames", "Success calls right"]);
  await page.locator("#corrections").scrollIntoViewIfNeeded();
  await page.evaluate(() => document.getElementById("corrections")?.scrollIntoView({ block: "start" }));
  await screenshot(page, "dashboard-corrections", { fullPage: false });
  assert.deepEqual(errors, []);
  await context.close();
});

test("a lead applies a camera's estimated clock offset on the episode page and reverts it", async () => {
  assert.ok(projectPath, "the first test made the project");
  const context = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  const page = await loginPage(server, context, "admin");
  const errors = watchErrors(page);
  await page.goto(`${server.url}${projectPath}/upload`);
  await page.fill("#batch", "clocks");
  await page.setInputFiles("#files", [join(import.meta.dirname, "..", "fixtures", "checks_faults.hdf5")]);
  await page.click("#upload-start");
  await page.waitForSelector("#upload-summary[data-done=true]", { timeout: 60_000 });
  const id = (await fileRows(page, "upload-list"))[0][2];
  /** @type {any[]} */
  let flags = [];
  for (let i = 0; i < 150 && !flags.some((f) => f.code === "clock_offset"); i++) {
    flags = await page.evaluate(async (e) => (await (await fetch(`/api/v1/episodes/${e}/flags`)).json()).flags, id);
    if (!flags.some((f) => f.code === "clock_offset")) await page.waitForTimeout(200);
  }
  const estimate = flags.find((f) => f.code === "clock_offset" && f.camera === "front");
  assert.ok(estimate, "the front camera's offset is found");
  await page.goto(`${server.url}/episodes/${id}`);
  await page.waitForSelector("#episode[data-ready=true]");
  const row = page.locator("#clock-offsets tr", { hasText: "camera front" });
  assert.equal((await row.locator(".clock-applied").textContent())?.trim(), "none");
  await row.getByRole("button", { name: /Apply the estimated offset/ }).click();
  await page.waitForSelector("#episode[data-ready=true]");
  const applied = (await page.locator("#clock-offsets tr", { hasText: "camera front" }).locator(".clock-applied").textContent())?.trim();
  assert.equal(applied, `${estimate.value >= 0 ? "+" : ""}${estimate.value.toFixed(3)} ms`);
  const detail = await page.evaluate(async (e) => (await (await fetch(`/api/v1/episodes/${e}`)).json()), id);
  assert.equal(detail.cameras.find((/** @type {any} */ c) => c.name === "front").clock_offset_ns, Math.round(Number(estimate.value.toFixed(3)) * 1e6));
  await screenshot(page, "episode-clock-offsets", { fullPage: false });
  await page.locator("#clock-offsets tr", { hasText: "camera front" }).getByRole("button", { name: /Revert/ }).click();
  await page.waitForSelector("#episode[data-ready=true]");
  assert.equal((await page.locator("#clock-offsets tr", { hasText: "camera front" }).locator(".clock-applied").textContent())?.trim(), "none");
  assert.deepEqual(errors, []);
  await context.close();
});

test("a ROS 2 bag uploaded with a topic mapping file is split into its episodes; a bad mapping is refused by name", async () => {
  assert.ok(projectPath, "the first test made the project");
  const context = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  const page = await loginPage(server, context, "admin");
  const errors = watchErrors(page);
  const fixtures = join(import.meta.dirname, "..", "fixtures");
  await page.goto(`${server.url}${projectPath}/upload`);
  await page.fill("#batch", "bags");
  await page.setInputFiles("#topics", [join(fixtures, "ros2_bag.topics.toml")]);
  await page.setInputFiles("#files", [join(fixtures, "ros2_zstd", "ros2_zstd.mcap")]);
  await page.click("#upload-start");
  await page.waitForSelector("#upload-summary[data-done=true]", { timeout: 60_000 });
  const rows = await fileRows(page, "upload-list");
  assert.deepEqual(rows.map((r) => r[0]), ["done", "ingested", "ingested"]);
  assert.equal(rows[0][1], "2 episodes");
  assert.deepEqual(await page.$$eval("#upload-list li .name", (ns) => ns.map((n) => n.textContent)),
    ["ros2_zstd.mcap", "ros2_zstd.mcap#first", "ros2_zstd.mcap#second"]);
  await screenshot(page, "upload-topics");
  const bad = join(server.dataDir, "bad-map.toml");
  writeFileSync(bad, '[topics."/a"]\nkind = "video"\n');
  await page.goto(`${server.url}${projectPath}/upload`);
  await page.setInputFiles("#topics", [bad]);
  await page.setInputFiles("#files", [join(fixtures, "ros2_zstd", "ros2_zstd.mcap")]);
  await page.click("#upload-start");
  await page.waitForSelector("#upload-summary[data-done=true]", { timeout: 60_000 });
  const [refused] = await fileRows(page, "upload-list");
  assert.equal(refused[0], "failed");
  assert.match(refused[1], /^refused: topics: topics\."\/a"\.kind = "video": expected camera or one of /);
  // The refusal is a 422 the browser logs; nothing else may be.
  assert.deepEqual(errors.filter((e) => !/status of 422/.test(e)), []);
  await context.close();
});
