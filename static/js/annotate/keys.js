// @ts-check
/**
 * Keyboard shortcuts and the help overlay listing them: one table of bindings, one keydown
 * listener, and each key is handled by exactly one binding (the first whose test matches).
 * Keys act only when focus is not in a text field, a select or a slider, except bindings
 * marked `always` (Ctrl+Enter submits from anywhere; Escape leaves the field).
 */

/**
 * `keys` and `label` are what the help overlay shows; `keepDefault` leaves the browser's own
 * handling of the key alone (every other match is `preventDefault`ed).
 * @typedef {{keys: string, label: string, test: (e: KeyboardEvent) => boolean, run: (e: KeyboardEvent) => void,
 *   always?: boolean, keepDefault?: boolean}} Binding
 */

/**
 * Whether `target` keeps its own keys: text fields, selects and sliders (arrows move a slider).
 * @param {EventTarget | null} target
 */
export function isTyping(target) {
  return target instanceof HTMLTextAreaElement
    || (target instanceof HTMLInputElement && !["radio", "checkbox", "button"].includes(target.type))
    || target instanceof HTMLSelectElement;
}

/**
 * Fills the help overlay's table and listens for the keys.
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
    // A modal dialog (the help, flag and skip) has the keys to itself: Ctrl+Enter in the skip
    // reason must not submit the annotation behind it.
    if (e.target instanceof Element && e.target.closest("dialog[open]")) return;
    const typing = isTyping(e.target);
    for (const b of bindings) {
      if ((!typing || b.always) && b.test(e)) {
        if (!b.keepDefault) e.preventDefault();
        b.run(e);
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

/**
 * A Ctrl (or Cmd) key test.
 * @param {string} key  lower case
 * @param {boolean} [shift]
 */
export function ctrl(key, shift = false) {
  return (/** @type {KeyboardEvent} */ e) => (e.ctrlKey || e.metaKey) && e.key.toLowerCase() === key && e.shiftKey === shift;
}
