// @ts-check
/**
 * The plot stack: the cards' order and which are collapsed, changed from each card's head (a
 * collapse button with `aria-expanded`, move up / move down buttons, or dragging the head onto
 * another card) and remembered per project in localStorage, so an annotator who put the
 * gripper first finds it first on the next episode. Streams are known by name; a stream the
 * saved order does not know keeps its default place among the others.
 */

/**
 * @typedef {{order: string[], collapsed: string[]}} StackPrefs
 * @typedef {{name: string, card: HTMLElement, head: HTMLElement, toggle: HTMLButtonElement,
 *   up: HTMLButtonElement, down: HTMLButtonElement}} StackItem
 */

const DRAG_TYPE = "application/x-cairn-plot";

/**
 * Saved preferences, tolerant of anything (absent, old, hand-edited or unreadable storage).
 * @param {Pick<Storage, "getItem"> | null} storage
 * @param {string | null | undefined} key
 * @returns {StackPrefs}
 */
export function readPrefs(storage, key) {
  /** @type {StackPrefs} */
  const none = { order: [], collapsed: [] };
  if (!storage || !key) return none;
  try {
    const v = JSON.parse(storage.getItem(key) ?? "null");
    const names = (/** @type {unknown} */ a) => (Array.isArray(a) ? a.filter((n) => typeof n === "string") : []);
    return v && typeof v === "object" ? { order: names(v.order), collapsed: names(v.collapsed) } : none;
  } catch {
    return none;
  }
}

/**
 * @param {Pick<Storage, "setItem"> | null} storage
 * @param {string | null | undefined} key
 * @param {StackPrefs} prefs
 */
export function writePrefs(storage, key, prefs) {
  if (!storage || !key) return;
  try {
    storage.setItem(key, JSON.stringify(prefs));
  } catch {
    // Storage full or refused: the order still holds on this page.
  }
}

/**
 * The stack's order: the saved names that are streams of this episode, in their saved order,
 * with every other stream inserted where the default order has it: after the lowest of the
 * streams it follows by default (first when it is first by default).
 * @param {string[]} defaults  the default order
 * @param {string[]} saved
 * @returns {string[]}
 */
export function arrange(defaults, saved) {
  const out = saved.filter((n, i) => defaults.includes(n) && saved.indexOf(n) === i);
  defaults.forEach((name, i) => {
    if (out.includes(name)) return;
    const at = Math.max(-1, ...defaults.slice(0, i).map((n) => out.indexOf(n)));
    out.splice(at + 1, 0, name);
  });
  return out;
}

/**
 * `order` with `name` moved `by` places (clamped to the ends), or to just before `before`.
 * @param {string[]} order
 * @param {string} name
 * @param {{by: number} | {before: string | null}} where  `before: null` puts it last
 * @returns {string[]}
 */
export function moved(order, name, where) {
  const from = order.indexOf(name);
  if (from < 0) return order;
  const rest = order.filter((n) => n !== name);
  let to;
  if ("by" in where) to = Math.max(0, Math.min(rest.length, from + where.by));
  else to = where.before === null || !rest.includes(where.before) ? rest.length : rest.indexOf(where.before);
  rest.splice(to, 0, name);
  return rest;
}

/**
 * Wires the cards' heads: applies the saved (or default) order and collapsed state, and keeps
 * both, the DOM and the storage in step as the annotator changes them.
 * @param {HTMLElement} list  the cards' container
 * @param {StackItem[]} items  in the default order
 * @param {{storageKey?: string | null, storage?: Storage | null,
 *   onCollapse: (name: string, collapsed: boolean) => void}} opts
 */
export function bindStack(list, items, { storageKey, storage, onCollapse }) {
  const store = storage === undefined ? safeLocalStorage() : storage;
  const prefs = readPrefs(store, storageKey);
  const byName = new Map(items.map((it) => [it.name, it]));
  let order = arrange(items.map((it) => it.name), prefs.order);
  const collapsed = new Set(prefs.collapsed.filter((n) => byName.has(n)));
  const save = () => writePrefs(store, storageKey, { order, collapsed: [...collapsed] });

  function layout() {
    order.forEach((name, i) => {
      const it = /** @type {StackItem} */ (byName.get(name));
      list.append(it.card); // appending in order moves each card to its place
      it.up.disabled = i === 0;
      it.down.disabled = i === order.length - 1;
    });
  }

  /** @param {string} name @param {{by: number} | {before: string | null}} where */
  function move(name, where) {
    const next = moved(order, name, where);
    if (next.join("\n") === order.join("\n")) return;
    const focused = document.activeElement;
    order = next;
    layout();
    save();
    // Moving a node drops its focus; the key user keeps going from the same button (or the
    // other one, when this one just became disabled at an end).
    const it = /** @type {StackItem} */ (byName.get(name));
    if (focused === it.up || focused === it.down) {
      const target = /** @type {HTMLButtonElement} */ (focused);
      (target.disabled ? (target === it.up ? it.down : it.up) : target).focus();
    }
  }

  /** @param {string} name @param {boolean} on */
  function setCollapsed(name, on) {
    const it = byName.get(name);
    if (!it) return;
    if (on) collapsed.add(name);
    else collapsed.delete(name);
    it.toggle.setAttribute("aria-expanded", String(!on));
    it.card.classList.toggle("is-collapsed", on);
    onCollapse(name, on);
  }

  let dragging = "";
  for (const it of items) {
    it.toggle.addEventListener("click", () => {
      setCollapsed(it.name, !collapsed.has(it.name));
      save();
    });
    it.up.addEventListener("click", () => move(it.name, { by: -1 }));
    it.down.addEventListener("click", () => move(it.name, { by: 1 }));
    it.head.draggable = true;
    it.head.addEventListener("dragstart", (e) => {
      dragging = it.name;
      e.dataTransfer?.setData(DRAG_TYPE, it.name);
      if (e.dataTransfer) e.dataTransfer.effectAllowed = "move";
      it.card.classList.add("is-dragging");
    });
    it.head.addEventListener("dragend", () => {
      dragging = "";
      for (const other of items) other.card.classList.remove("is-dragging", "drop-before", "drop-after");
    });
    it.card.addEventListener("dragover", (e) => {
      if (!dragging || dragging === it.name) return;
      e.preventDefault();
      const after = dropAfter(it.card, e.clientY);
      it.card.classList.toggle("drop-before", !after);
      it.card.classList.toggle("drop-after", after);
    });
    it.card.addEventListener("dragleave", () => it.card.classList.remove("drop-before", "drop-after"));
    it.card.addEventListener("drop", (e) => {
      if (!dragging || dragging === it.name) return;
      e.preventDefault();
      const rest = order.filter((n) => n !== dragging);
      const next = rest[rest.indexOf(it.name) + 1] ?? null;
      move(dragging, { before: dropAfter(it.card, e.clientY) ? next : it.name });
    });
  }
  layout();
  for (const name of collapsed) setCollapsed(name, true);
  return {
    /** The stream names, top to bottom. */
    order: () => [...order],
    /** @param {string} name */
    isCollapsed: (name) => collapsed.has(name),
  };
}

/**
 * @param {HTMLElement} card
 * @param {number} y
 */
function dropAfter(card, y) {
  const r = card.getBoundingClientRect();
  return y > r.top + r.height / 2;
}

/** localStorage, or null where reading it throws (storage disabled). */
function safeLocalStorage() {
  try {
    return window.localStorage;
  } catch {
    return null;
  }
}
