// Test harness for the browser tests: a real `cairn` server on a fresh data dir with the demo
// set up, and a real headless Chromium (Debian's package) driven by playwright-core.
import { spawn, execFileSync } from "node:child_process";
import { mkdtempSync, mkdirSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { join, resolve } from "node:path";
import { chromium } from "playwright-core";

const root = resolve(import.meta.dirname, "..", "..");
const bin = process.env.CAIRN_BIN ?? join(root, "target", "debug", "cairn");

/**
 * Starts `cairn demo` setup and `cairn serve` on a free port.
 * @param {string[]} [demoArgs]  extra `cairn demo` arguments (the default is a small demo)
 * @param {{config?: (dataDir: string) => string}} [opts]  a TOML config file for `serve`, made
 *   from the data folder's path
 * @returns {Promise<{url: string, dataDir: string, passwords: Record<string, string>, stop: () => Promise<void>}>}
 */
export async function startServer(demoArgs = ["--episodes", "3", "--seconds", "3"], opts = {}) {
  const dataDir = mkdtempSync(join(tmpdir(), "cairn-e2e-"));
  // A small demo: the debug binary renders demo frames slowly.
  const out = execFileSync(bin, ["--data-dir", dataDir, "demo", "--no-serve", ...demoArgs], {
    encoding: "utf8",
    env: { ...process.env, RUST_LOG: "warn" },
  });
  /** @type {Record<string, string>} */
  const passwords = {};
  for (const m of out.matchAll(/user (\S+)\s+\S+\s+password (\S+)/g)) {
    passwords[m[1]] = m[2];
  }
  const configArgs = [];
  if (opts.config) {
    const file = join(dataDir, "e2e.toml");
    writeFileSync(file, opts.config(dataDir));
    configArgs.push("--config", file);
  }
  const child = spawn(bin, [...configArgs, "--data-dir", dataDir, "serve", "--listen", "127.0.0.1:0"], {
    env: { ...process.env, RUST_LOG: "info" },
    stdio: ["ignore", "ignore", "pipe"],
  });
  const url = await new Promise((resolveUrl, reject) => {
    let log = "";
    child.stderr.on("data", (chunk) => {
      log += chunk;
      const m = log.match(/listening on (http:\/\/[\d.:]+)/);
      if (m) resolveUrl(m[1]);
    });
    child.on("exit", (code) => reject(new Error(`cairn serve exited with ${code}: ${log}`)));
  });
  return {
    url,
    dataDir,
    passwords,
    stop: async () => {
      const exited = new Promise((r) => child.on("exit", r));
      child.kill("SIGTERM");
      await exited;
      rmSync(dataDir, { recursive: true, force: true });
    },
  };
}

/** Launches headless Chromium with the flags this machine's closed network needs. */
export async function launchBrowser() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    args: [
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
    ],
  });
}

/**
 * Collects console errors and page errors (a CSP violation shows up as a console error).
 * @param {import("playwright-core").Page} page
 */
export function watchErrors(page) {
  /** @type {string[]} */
  const errors = [];
  page.on("console", (msg) => {
    if (msg.type() === "error") errors.push(msg.text());
  });
  page.on("pageerror", (err) => errors.push(String(err)));
  return errors;
}

/**
 * Saves a screenshot when CAIRN_SCREENSHOTS names a folder (docs/screenshots is the usual one).
 * @param {import("playwright-core").Page} page
 * @param {string} name
 * @param {{fullPage?: boolean}} [opts]  `fullPage: false` saves the viewport only: what a page
 *   whose side panel scrolls on its own (the reconcile page) shows
 */
export async function screenshot(page, name, { fullPage = true } = {}) {
  const dir = process.env.CAIRN_SCREENSHOTS;
  if (!dir) return;
  mkdirSync(dir, { recursive: true });
  await page.screenshot({ path: join(dir, `${name}.png`), fullPage });
}

/**
 * Opens a page in `context` and logs `user` in with the demo password.
 * @param {{url: string, passwords: Record<string, string>}} server
 * @param {import("playwright-core").BrowserContext} context
 * @param {string} user
 */
export async function loginPage(server, context, user) {
  const page = await context.newPage();
  await page.goto(`${server.url}/login`);
  await page.fill("input[name=username]", user);
  await page.fill("input[name=password]", server.passwords[user]);
  await page.press("input[name=password]", "Enter");
  await page.waitForURL(`${server.url}/projects`);
  return page;
}

/**
 * Waits until the page has rendered what happened so far: two animation frames, so that every
 * `requestAnimationFrame` callback scheduled before the call (the annotate page paints in one)
 * has run and its frame was presented. Pictures still loading are not waited for; tests that
 * need them wait for `#frame-readout[data-painted]`.
 * @param {import("playwright-core").Page} page
 */
export async function nextPaint(page) {
  await page.evaluate(() => new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(() => done(undefined)))));
}

/**
 * Presses a key `n` times; after each press, waits for the page's paint of it (`nextPaint`).
 * Playwright returns from a key press once the browser has delivered the key event to the page,
 * so its paint is what is left to wait for.
 * @param {import("playwright-core").Page} page
 * @param {string} key
 * @param {number} [n]
 */
export async function press(page, key, n = 1) {
  for (let i = 0; i < n; i++) {
    await page.keyboard.press(key);
    await nextPaint(page);
  }
}

/**
 * Logs in through the form with the keyboard alone, from a login page that is open (the
 * username field takes focus on arrival: autofocus lands at the first rendering after load),
 * and waits for the projects page.
 * @param {import("playwright-core").Page} page
 * @param {{url: string, passwords: Record<string, string>}} server
 * @param {string} user
 */
export async function keyboardLogin(page, server, user) {
  await page.waitForSelector("input[name=username]:focus");
  await page.keyboard.type(user);
  await page.keyboard.press("Tab");
  await page.keyboard.type(server.passwords[user]);
  await page.keyboard.press("Enter");
  await page.waitForURL(`${server.url}/projects`);
}
