// @ts-check
/**
 * Keyboard shortcuts for every action, and the help overlay listing them. Keys act only when
 * focus is not in a text field, a select or a slider (Ctrl+Enter always does; Escape leaves
 * the field).
 */

/**
 * @typedef {{keys: string, label: string, test: (e: KeyboardEvent) => boolean, run: () => void, always?: boolean}} Binding
 */

/**
 * @param {Binding[]} bindings
 * @param {HTMLDialogElement} help
 */
export function installKeys(bindings, help) {
  const table = /** @type {HTMLTableElement} */ (help.querySelector("#help-keys"));
  table.replaceChildren(
    ...bindings.map((b) => {
      const tr = document.createElement("tr");
      const k = document.createElement("td");
      for (const part of b.keys.split(" / ")) {
        const kbd = document.createElement("kbd");
        kbd.textContent = part;
        k.append(kbd, " ");
      }
      const d = document.createElement("td");
      d.textContent = b.label;
      tr.append(k, d);
      return tr;
    }),
  );
  document.addEventListener("keydown", (e) => {
    const t = /** @type {HTMLElement} */ (e.target);
    // Text fields, selects and sliders keep their own keys (arrows move a slider); Escape
    // leaves them and gives the keys back to the timeline.
    const typing = t instanceof HTMLTextAreaElement
      || (t instanceof HTMLInputElement && !["radio", "checkbox", "button"].includes(t.type))
      || t instanceof HTMLSelectElement;
    if (typing && e.key === "Escape") {
      t.blur();
      return;
    }
    for (const b of bindings) {
      if ((!typing || b.always) && b.test(e)) {
        e.preventDefault();
        b.run();
        return;
      }
    }
  });
}

/**
 * A plain key test: `key` with no Ctrl/Alt/Meta, and Shift as given.
 * @param {string} key
 * @param {boolean} [shift]
 */
export function plain(key, shift = false) {
  return (/** @type {KeyboardEvent} */ e) => e.key === key && !e.ctrlKey && !e.metaKey && !e.altKey && e.shiftKey === shift;
}
