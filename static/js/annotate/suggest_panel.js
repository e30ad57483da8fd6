// @ts-check
/**
 * The suggestions' side panel: the success hint with its Accept button, Accept nearest (A)
 * and Accept all (Shift+A), and one row per suggestion (pending or dealt with) with its own
 * Accept. Redrawn when the document changes, since what is pending follows the marks. Text is
 * set with `textContent` only.
 */

import { suggestionList, pending, nearest, acceptCommand, describe } from "./suggest.js";

export class SuggestPanel {
  /**
   * @param {HTMLElement} section  `#suggestions`, hidden until suggestions arrive
   * @param {import("./store.js").Store} store
   * @param {{setSuggestions(list: import("./suggest.js").Suggestion[]): void}} timeline
   */
  constructor(section, store, timeline) {
    this.section = section;
    this.store = store;
    this.timeline = timeline;
    /** @type {import("./suggest.js").Suggestion[]} */
    this.list = [];
    /** @type {import("./suggest.js").SuccessHint | null} */
    this.success = null;
    const $ = (/** @type {string} */ sel) => /** @type {HTMLElement} */ (section.querySelector(sel));
    this.rows = $("#suggestion-list");
    this.hint = $("#suggest-success");
    this.count = $("#suggest-count");
    $("#accept-nearest").addEventListener("click", () => this.acceptNearest());
    $("#accept-all").addEventListener("click", () => this.acceptAll());
    store.subscribe((c) => {
      if (c.docChanged) this.render();
    });
  }

  /** @param {import("./suggest.js").SuggestionsBody} body */
  set(body) {
    this.list = suggestionList(body);
    this.success = body.success;
    this.section.hidden = false;
    this.section.dataset.count = String(this.list.length);
    this.timeline.setSuggestions(this.list);
    this.render();
  }

  /** Accepts the pending suggestion nearest the playhead in the active lane; says what it did. */
  acceptNearest() {
    const s = nearest(this.list, this.store.doc, this.store.frame, this.store.arm);
    if (!s) return "no pending suggestion in this lane";
    this.store.dispatch(acceptCommand([s]));
    return `accepted: ${describe(s)}`;
  }

  /** Accepts every pending suggestion (one undo step). */
  acceptAll() {
    const open = this.list.filter((s) => pending(this.store.doc, s));
    if (!open.length) return "no pending suggestion";
    this.store.dispatch(acceptCommand(open));
    return `accepted ${open.length} suggestion${open.length > 1 ? "s" : ""}`;
  }

  render() {
    const doc = this.store.doc;
    const open = this.list.filter((s) => pending(doc, s)).length;
    this.count.textContent = this.list.length ? `${open} of ${this.list.length} pending` : "none yet: the detectors have not run on this episode";
    this.rows.replaceChildren(
      ...this.list.map((s) => {
        const li = document.createElement("li");
        const waiting = pending(doc, s);
        li.className = waiting ? "pending" : "done";
        li.dataset.kind = s.kind;
        li.dataset.frame = String(s.frame);
        const go = document.createElement("button");
        go.type = "button";
        go.className = "link";
        go.textContent = describe(s);
        go.addEventListener("click", () => this.store.dispatch({ type: "seek", frame: s.frame }));
        const ok = document.createElement("button");
        ok.type = "button";
        ok.className = "link";
        ok.textContent = waiting ? "accept" : "marked";
        ok.disabled = !waiting || this.store.readOnly;
        ok.setAttribute("aria-label", `accept ${describe(s)}`);
        ok.addEventListener("click", () => this.store.dispatch(acceptCommand([s])));
        li.append(go, ok);
        return li;
      }),
    );
    const h = this.success;
    this.hint.hidden = !h;
    if (!h) return;
    const said = h.success ? "success" : "failure";
    const why = h.reason ? `: ${h.reason}` : "";
    const text = document.createElement("span");
    text.textContent = `Suggested outcome: ${said} · ${Math.round(h.confidence * 100)}% (${h.source})${why}`;
    const take = document.createElement("button");
    take.type = "button";
    take.id = "accept-success";
    take.className = "link";
    const taken = doc.form.success === h.success;
    take.textContent = taken ? "set" : "accept";
    take.disabled = taken || this.store.readOnly;
    take.addEventListener("click", () => this.store.dispatch({ type: "setForm", patch: { success: h.success } }));
    this.hint.replaceChildren(text, " ", take);
  }
}
