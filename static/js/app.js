// @ts-check
/**
 * Small progressive enhancements for the server-rendered pages. Every page works without it.
 * - Forms whose buttons carry `data-confirm` ask before submitting (no inline handlers: CSP).
 * - Times marked `<time data-ms>` are shown in the browser's local time zone.
 */

for (const button of document.querySelectorAll("button[data-confirm]")) {
  button.addEventListener("click", (event) => {
    const text = button.getAttribute("data-confirm") ?? "Are you sure?";
    if (!window.confirm(text)) {
      event.preventDefault();
    }
  });
}

for (const el of document.querySelectorAll("time[data-ms]")) {
  const ms = Number(el.getAttribute("data-ms"));
  if (Number.isFinite(ms)) {
    el.setAttribute("datetime", new Date(ms).toISOString());
    el.setAttribute("title", el.textContent ?? "");
    el.textContent = new Date(ms).toLocaleString();
  }
}
