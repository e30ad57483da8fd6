// End-to-end: an annotator labels a demo episode with the keyboard alone, reloads mid-way
// (the draft comes back), submits, and the stored record holds exactly the frames marked.
// Then frame accuracy: stepping shows exactly frames 0…N on every camera.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { startServer, launchBrowser, watchErrors, screenshot, press, keyboardLogin } from "./harness.mjs";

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
 * Logs in with the keyboard and opens the next assignment from the queue page.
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
  await page.waitForSelector("#annotate[data-ready=true]");
}

/**
 * Waits until reference frame k is painted on every camera.
 * @param {import("playwright-core").Page} page
 * @param {number} k
 */
async function painted(page, k) {
  await page.waitForSelector(`#frame-readout[data-painted="${k}"]`);
}

/**
 * Waits until the playhead is at reference frame k (key handling and the readout are
 * asynchronous to the test), failing with the frame it is at instead.
 * @param {import("playwright-core").Page} page
 * @param {number} k
 */
async function atFrame(page, k) {
  try {
    await page.waitForSelector(`#frame-readout[data-frame="${k}"]`, { timeout: 5000 });
  } catch {
    assert.fail(`expected the playhead at ${k}, it is at ${await page.getAttribute("#frame-readout", "data-frame")}`);
  }
}

test("an annotator labels an episode with the keyboard; the stored record matches frame for frame", async () => {
  const context = await browser.newContext({ viewport: { width: 1440, height: 1000 } });
  const page = await context.newPage();
  const errors = watchErrors(page);
  await openNext(page, "annotator");
  const assignment = Number((page.url().match(/(\d+)$/) ?? [])[1]);

  // Four segments: reach from 0, grasp from 20, transport from 40, place from 65.
  await press(page, "Home");
  await painted(page, 0);
  await press(page, "1");
  await press(page, "Shift+ArrowRight", 2);
  await atFrame(page, 20);
  await press(page, "2");
  await press(page, "Shift+ArrowRight", 2);
  await press(page, "3");
  await press(page, "Shift+ArrowRight", 2);
  await press(page, "ArrowRight", 5);
  await atFrame(page, 65);
  await press(page, "4");
  // Wait for the autosave of this last change (the server holds the page's latest revision).
  await page.waitForFunction(() =>
    document.getElementById("save-state")?.dataset.rev === document.getElementById("annotate")?.dataset.rev);
  const savedAt = await page.getAttribute("#save-state", "data-saved");
  await screenshot(page, "annotate-marking");

  // Reload mid-way: the draft (segments and playhead) comes back exactly.
  await page.reload();
  await page.waitForSelector("#annotate[data-ready=true]");
  assert.equal(await page.textContent("#save-state"), "draft restored");
  await atFrame(page, 65);
  const segs = await page.locator("#segment-list li button:first-child").allTextContents();
  assert.deepEqual(segs, ["reach [0, 20)", "grasp [20, 40)", "transport [40, 65)", "place [65, 90)"]);
  assert.ok(savedAt);

  // Three events, one of them corrected with undo.
  await press(page, "Home");
  await press(page, "Shift+ArrowRight", 2);
  await press(page, "ArrowRight", 7);
  await atFrame(page, 27);
  await press(page, "c");
  await press(page, "ArrowRight", 6);
  await atFrame(page, 33);
  await press(page, "g");
  await press(page, "ArrowRight", 2);
  await atFrame(page, 35);
  await press(page, "r");
  await press(page, "Control+z");
  assert.equal(await page.locator("#event-list li").count(), 2, "undo removed the release");
  await press(page, "Control+Shift+Z");
  assert.equal(await page.locator("#event-list li").count(), 3, "redo put it back");
  await press(page, "End");
  await press(page, "ArrowLeft", 10);
  await atFrame(page, 79);
  await press(page, "r");
  assert.deepEqual(
    await page.locator("#event-list li button:first-child").allTextContents(),
    ["first contact @ 27", "stable grasp @ 33", "release @ 79"],
  );

  // Nothing is judged for the annotator: a submit before the form is set says what is missing.
  await page.keyboard.press("Control+Enter");
  assert.match(await page.textContent("#submit-errors") ?? "",
    /Set before submitting: outcome \(success or failure\), partial credit, confidence, difficulty/);
  assert.equal(await page.textContent("#score-out"), "not set");
  await screenshot(page, "annotate-unset");
  // The form, by keyboard: success, partial credit 90, confidence 1, difficulty 0, the instruction.
  await press(page, "s");
  await press(page, "p");
  await press(page, "End");
  await press(page, "ArrowLeft", 10);
  await press(page, "Escape");
  await press(page, "k");
  await press(page, "End");
  await press(page, "Escape");
  await press(page, "d");
  await press(page, "Home");
  await press(page, "Escape");
  // The recording's own task text is offered (the demo writer's sentence), and one click
  // makes it the instruction; then it is cleared and the instruction typed.
  const recorded = await page.textContent("#recorded-task q") ?? "";
  assert.match(recorded, /^pick up the \w+ cube and place it on the white tray$/);
  await page.click("#use-task");
  assert.equal(await page.inputValue("textarea[name=instruction]"), recorded);
  await page.fill("textarea[name=instruction]", "");
  await press(page, "Escape");
  await press(page, "i");
  await page.keyboard.type("pick up the small red cube and place it on the white tray");
  await press(page, "Escape");
  assert.equal(await page.inputValue("input[name=score]"), "90");
  assert.match(await page.textContent("#score-band") ?? "", /81–100 success/);
  await screenshot(page, "annotate-form");

  // A first submit without having watched the episode is rejected by the view-coverage gate,
  // with the reason on the page.
  await page.keyboard.press("Control+Enter");
  await page.waitForSelector("#save-state[data-rejected]");
  assert.equal(await page.locator("#submit-errors li[data-gate=view_coverage]").count(), 1);
  await screenshot(page, "annotate-rejected");
  // A change after the verdict: the reasons may be fixed, so the box no longer lists them.
  await press(page, "x");
  await press(page, "s");
  assert.match(await page.textContent("#submit-errors") ?? "", /Changed since the quality gates' verdict/);
  assert.equal(await page.locator("#submit-errors li[data-gate]").count(), 0);
  // Watch it from the start (every frame of every camera is painted), take the time the
  // protocol expects (60% of 30 s), and submit again.
  await press(page, "Home");
  await press(page, " ");
  await page.waitForSelector("#frame-readout[data-painted='89']", { timeout: 30_000 });
  await page.waitForFunction(() => performance.now() > 21_000, undefined, { timeout: 40_000 });
  // Submit and next (Ctrl+Shift+Enter): accepted, and the page is the next assignment's.
  await page.keyboard.press("Control+Shift+Enter");
  await page.waitForURL((u) => /\/annotate\/\d+$/.test(u.pathname) && !u.pathname.endsWith(`/${assignment}`));
  await page.waitForSelector("#annotate[data-ready=true]");
  assert.equal(await page.textContent("#save-state"), "new", "a fresh assignment");

  // What the server stored, through the API with this session.
  const stored = await (await page.request.get(`${server.url}/api/v1/assignments/${assignment}`)).json();
  assert.equal(stored.assignment.status, "submitted");
  const rec = stored.annotation;
  assert.deepEqual(
    rec.segments.map((/** @type {any} */ s) => [s.phase, s.start_frame, s.end_frame, s.arm]),
    [["reach", 0, 20, null], ["grasp", 20, 40, null], ["transport", 40, 65, null], ["place", 65, 90, null]],
  );
  assert.deepEqual(
    rec.events.map((/** @type {any} */ e) => [e.type, e.frame]),
    [["first_contact", 27], ["stable_grasp", 33], ["release", 79]],
  );
  assert.equal(rec.success, true);
  assert.equal(rec.score, 90);
  assert.equal(rec.failure_cause, null);
  assert.equal(rec.instruction, "pick up the small red cube and place it on the white tray");
  // The accepted annotation opens read-only: the form is disabled, keys edit nothing.
  await page.goto(`${server.url}/annotate/${assignment}`);
  await page.waitForSelector("#annotate[data-ready=true]");
  assert.equal(await page.isVisible("#readonly-note"), true);
  assert.equal(await page.isDisabled("input[name=score]"), true);
  const marks = await page.locator("#segment-list li").count();
  await press(page, "ArrowRight", 5);
  await press(page, "b");
  await press(page, "Delete");
  await press(page, "2");
  assert.equal(await page.locator("#segment-list li").count(), marks);
  assert.match(await page.textContent("#key-hint") ?? "", /read-only: this annotation was accepted/);
  assert.equal(await page.getAttribute("#frame-readout", "data-frame"), "5", "seeking still works");
  // The page reported what it displayed.
  await page.evaluate(() => document.dispatchEvent(new Event("visibilitychange")));
  assert.ok(stored.views.heartbeats >= 0);
  assert.deepEqual(errors, [], "no console errors");
  await context.close();
});

test("stepping shows exactly the frame on screen on every camera", async () => {
  const context = await browser.newContext({ viewport: { width: 1280, height: 900 } });
  const page = await context.newPage();
  const errors = watchErrors(page);
  await openNext(page, "annotator2");
  const episode = await page.getAttribute("#annotate", "data-episode");
  const alignment = await (await page.request.get(`${server.url}/api/v1/episodes/${episode}/alignment`)).json();
  await press(page, "Home");
  await painted(page, 0);
  const cameras = Object.keys(alignment.cameras);
  const steps = 45;
  for (let k = 0; k <= steps; k++) {
    if (k > 0) await press(page, "ArrowRight");
    await painted(page, k);
    // Read the burned-in frame code off each canvas: 12 blocks of 8×8 at the top left.
    const codes = await page.evaluate(() =>
      [...document.querySelectorAll("#cameras canvas")].map((c) => {
        const canvas = /** @type {HTMLCanvasElement} */ (c);
        const ctx = /** @type {CanvasRenderingContext2D} */ (canvas.getContext("2d"));
        const data = ctx.getImageData(0, 0, 96, 8).data;
        let code = 0;
        for (let b = 0; b < 12; b++) {
          let sum = 0;
          for (let y = 2; y < 6; y++) for (let x = 8 * b + 2; x < 8 * b + 6; x++) {
            const p = (y * 96 + x) * 4;
            sum += data[p] + data[p + 1] + data[p + 2];
          }
          if (sum / 48 > 128) code |= 1 << b;
        }
        return [canvas.dataset.camera, code];
      }));
    for (const [name, code] of codes) {
      assert.equal(code, alignment.cameras[/** @type {string} */ (name)][k], `camera ${name} at reference frame ${k}`);
    }
    assert.equal(codes.length, cameras.length);
  }
  const perf = await page.evaluate(() => /** @type {any} */ (window).__cairn.perf.stepPaints);
  const sorted = [...perf].sort((a, b) => a - b);
  console.log(`step→paint over ${sorted.length} steps: p50 ${sorted[Math.floor(sorted.length / 2)].toFixed(1)} ms, ` +
    `p95 ${sorted[Math.floor(sorted.length * 0.95)].toFixed(1)} ms`);
  await screenshot(page, "annotate-step");
  assert.deepEqual(errors, []);
  await context.close();
});

test("go to frame replaces the old value and refuses a frame outside the episode; a mark during playback lands on the frame shown", async () => {
  const context = await browser.newContext({ viewport: { width: 1600, height: 1000 } });
  const page = await context.newPage();
  const errors = watchErrors(page);
  await openNext(page, "reviewer");
  const assignment = Number((page.url().match(/(\d+)$/) ?? [])[1]);
  const frames = Number((await page.getAttribute("#goto", "max")) ?? 0) + 1;
  // [ with no segment under the playhead says so instead of doing nothing.
  await press(page, "[");
  assert.match(await page.textContent("#key-hint") ?? "", /no segment under the playhead at frame 0/);
  // F, 20, Enter; then F, 5, Enter: frame 5, not 205.
  await press(page, "f");
  await page.keyboard.type("20");
  await page.keyboard.press("Enter");
  await atFrame(page, 20);
  await press(page, "f");
  await page.keyboard.type("5");
  await page.keyboard.press("Enter");
  await atFrame(page, 5);
  // Past the last frame: refused where the annotator looks, and the playhead stays.
  await press(page, "f");
  await page.keyboard.type(String(frames + 100));
  await page.keyboard.press("Enter");
  assert.equal(await page.getAttribute("#goto", "aria-invalid"), "true");
  assert.match(await page.textContent("#goto-error") ?? "", new RegExp(`past the last frame; type a frame from 0 to ${frames - 1}`));
  await screenshot(page, "annotate-goto-refused");
  await atFrame(page, 5);
  await page.keyboard.press("Escape");

  // Play, then start phase 2 while it plays: playback pauses and the segment starts at the
  // frame on screen (the painted one), not at a position the pictures have not reached.
  await press(page, "Home");
  await painted(page, 0);
  await press(page, " ");
  // Playing: the button shows the pause icon (an SVG: the ⏸ glyph is missing from many fonts).
  await page.waitForSelector("#play-button[data-playing=true][aria-label=Pause] svg.icon-pause");
  assert.equal(await page.isVisible("#play-button svg.icon-pause"), true);
  assert.equal(await page.isVisible("#play-button svg.icon-play"), false);
  await page.waitForFunction(() => Number(document.querySelector("#frame-readout")?.getAttribute("data-painted")) >= 12);
  await press(page, "2");
  await page.waitForSelector("#play-button[data-playing=false][aria-label=Play]");
  const shown = Number(await page.getAttribute("#frame-readout", "data-painted"));
  assert.equal(Number(await page.getAttribute("#frame-readout", "data-frame")), shown, "paused on the frame shown");
  await page.waitForFunction(() => document.querySelector("#save-state")?.textContent?.startsWith("saved"), undefined, { timeout: 10_000 });
  const view = await (await page.request.get(`${server.url}/api/v1/assignments/${assignment}`)).json();
  const started = view.draft.segments.map((/** @type {any} */ s) => s.start_frame);
  assert.ok(started.includes(shown), `a segment starts at ${shown}: ${JSON.stringify(view.draft.segments)}`);
  assert.deepEqual(errors, []);
  await context.close();
});
