// @ts-check
/**
 * Small progressive enhancements for the server-rendered pages. Every page works without it.
 * - Forms whose buttons carry `data-confirm` ask before submitting (no inline handlers: CSP).
 * - Times marked `<time data-ms>` are shown in the browser's local time zone.
 * - A "select all" checkbox (`data-select-all`) for the bulk forms.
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

// A checkbox with `data-select-all="NAME"` checks or clears every checkbox named NAME in its
// form, and shows "some" (indeterminate) when only part of them are checked.
for (const all of document.querySelectorAll("input[data-select-all]")) {
  const box = /** @type {HTMLInputElement} */ (all);
  const name = box.getAttribute("data-select-all") ?? "";
  const items = () => /** @type {HTMLInputElement[]} */ ([...(box.form?.elements ?? [])].filter(
    (el) => el instanceof HTMLInputElement && el.type === "checkbox" && el.name === name));
  const sync = () => {
    const checked = items().filter((el) => el.checked).length;
    box.checked = checked > 0 && checked === items().length;
    box.indeterminate = checked > 0 && checked < items().length;
  };
  box.addEventListener("change", () => {
    for (const el of items()) el.checked = box.checked;
  });
  for (const el of items()) el.addEventListener("change", sync);
  sync();
}
