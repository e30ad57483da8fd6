// End-to-end: logging in with the keyboard, the project pages per role, logging out.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { startServer, launchBrowser, watchErrors, screenshot, keyboardLogin as typeLogin } from "./harness.mjs";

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
 * Logs in through the form using only the keyboard.
 * @param {import("playwright-core").Page} page
 * @param {string} user
 */
async function keyboardLogin(page, user) {
  await page.goto(`${server.url}/projects`);
  assert.match(page.url(), /\/login\?next=\/projects$/);
  // The username field has the focus on arrival; Tab moves to the password; Enter submits.
  await typeLogin(page, server, user);
}

test("demo printed a password for every demo user", () => {
  for (const user of ["annotator", "annotator2", "reviewer", "lead", "admin"]) {
    assert.ok(server.passwords[user]?.length === 20, `no password for ${user}`);
  }
});

test("an annotator logs in with the keyboard, sees the demo project, and logs out", async () => {
  const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
  const page = await context.newPage();
  const errors = watchErrors(page);

  await page.goto(`${server.url}/login`);
  await screenshot(page, "login");
  await page.fill("input[name=username]", "annotator");
  await page.fill("input[name=password]", "definitely not it");
  await page.press("input[name=password]", "Enter");
  await page.waitForSelector(".alert.error");
  assert.equal(await page.textContent(".alert.error"), "invalid username or password");
  assert.equal(await page.inputValue("input[name=username]"), "annotator", "the username is kept");

  await keyboardLogin(page, "annotator");
  assert.equal(await page.textContent(".who .user"), "annotator");
  assert.equal(await page.locator("a", { hasText: "Demo pick-place" }).count(), 1);
  const createForms = await page.locator("form[action='/projects']").count();
  assert.equal(createForms, 0, "annotators cannot create projects");
  await screenshot(page, "projects-annotator");

  await page.click("text=Demo pick-place");
  await page.waitForURL(/\/projects\/\d+$/);
  const members = await page.locator("#members table.list tbody tr td:first-child").allTextContents();
  assert.deepEqual(members.sort(), ["admin", "annotator", "annotator2", "lead", "reviewer"]);
  assert.equal(await page.locator("button", { hasText: "Remove" }).count(), 0, "no member management");

  const cookies = await context.cookies();
  const session = cookies.find((c) => c.name === "cairn_session");
  assert.ok(session?.httpOnly, "session cookie is HttpOnly");
  assert.equal(session?.sameSite, "Lax");

  await page.click("text=Log out");
  await page.waitForURL(`${server.url}/login`);
  await page.goto(`${server.url}/projects`);
  assert.match(page.url(), /\/login/, "logged out for real");
  // The failed login above answered 401 on purpose; anything else (a CSP violation, a
  // script error) fails the test.
  const unexpected = errors.filter((e) => !e.includes("status of 401"));
  assert.deepEqual(unexpected, [], "no console errors (CSP violations would show here)");
  await context.close();
});

test("a lead creates a project and manages its members in the browser", async () => {
  const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
  const page = await context.newPage();
  const errors = watchErrors(page);
  await keyboardLogin(page, "lead");
  await screenshot(page, "projects-lead");

  await page.fill("form[action='/projects'] input[name=name]", "Drawer <b>opening</b>");
  await page.selectOption("form[action='/projects'] select[name=task_type]", "drawer");
  await page.click("form[action='/projects'] button");
  await page.waitForURL(/\/projects\/\d+$/);
  assert.equal(await page.textContent("h1"), "Drawer <b>opening</b>", "text shown as text, not HTML");
  assert.equal(await page.locator("h1 b").count(), 0);

  await page.fill("input[name=username]", "annotator2");
  await page.click("button:text('Add')");
  await page.waitForSelector("td:text('annotator2')");
  page.once("dialog", (d) => d.accept());
  await page.click("button[aria-label='Remove annotator2']");
  await page.waitForURL(/\/projects\/\d+$/);
  assert.equal(await page.locator("td:text('annotator2')").count(), 0);
  await page.fill("input[name=username]", "annotator2");
  await page.click("button:text('Add')");
  await page.waitForSelector("td:text('annotator2')");
  await screenshot(page, "project-lead");

  await page.click("nav >> text=Account");
  await page.fill("input[name=label]", "ingest pipeline");
  await page.click("button:text('Create token')");
  const token = await page.textContent("#new-token");
  assert.match(token ?? "", /^cairn_[0-9a-f]{64}$/);
  await screenshot(page, "account");
  // The token works for scripts.
  const resp = await fetch(`${server.url}/api/v1/me`, { headers: { Authorization: `Bearer ${token}` } });
  assert.equal(resp.status, 200);
  assert.equal((await resp.json()).user.username, "lead");
  assert.deepEqual(errors, []);
  await context.close();
});

test("an admin adds a user, who logs in with the password shown once; disabled, they cannot", async () => {
  const context = await browser.newContext({ viewport: { width: 1300, height: 900 } });
  const page = await context.newPage();
  const errors = watchErrors(page);
  await page.goto(`${server.url}/login`);
  await typeLogin(page, server, "admin");
  await page.click("nav >> text=Users");
  await page.waitForURL(/\/admin\/users$/);
  await page.fill("#add-user input[name=username]", "newcomer");
  await page.selectOption("#add-user select[name=role]", "annotator");
  await page.click("#add-user button[type=submit]");
  const shown = await page.textContent("#new-password code");
  assert.match(shown ?? "", /^[A-Za-z0-9]{20}$/);
  assert.equal(await page.locator("tr[data-user=newcomer]").count(), 1);
  await screenshot(page, "admin-users");

  const other = await browser.newContext();
  const login = async () => {
    const p = await other.newPage();
    await p.goto(`${server.url}/login`);
    await p.fill("input[name=username]", "newcomer");
    await p.fill("input[name=password]", shown ?? "");
    await p.press("input[name=password]", "Enter");
    await p.waitForLoadState("domcontentloaded");
    const url = p.url();
    await p.close();
    return url;
  };
  assert.match(await login(), /\/projects$/, "the shown password logs in");
  await other.clearCookies();
  await page.click("tr[data-user=newcomer] button:text('Disable')");
  assert.match(await page.textContent(".alert.ok") ?? "", /newcomer is disabled/);
  assert.match(await login(), /\/login/, "a disabled account cannot log in");
  await other.close();
  assert.deepEqual(errors, []);
  await context.close();
});
