// @ts-check
/** The episode form and the lists of marks, bound to the store both ways. */

/** Partial-credit bands and training weights (shared/domain.md). */
export function scoreBand(/** @type {number} */ s) {
  if (s <= 20) return "0–20 complete failure · excluded from training";
  if (s <= 40) return "21–40 approach ok, grasp failed · excluded from full-task training";
  if (s <= 60) return "41–60 grasp ok, task failed · weight 0.3–0.5";
  if (s <= 80) return "61–80 mostly complete, imprecise · weight 0.7";
  return "81–100 success · weight 1.0";
}

/**
 * @param {HTMLFormElement} form
 * @param {import("./store.js").Store} store
 */
export function bindForm(form, store) {
  const el = (/** @type {string} */ name) => /** @type {HTMLInputElement} */ (form.elements.namedItem(name));
  const out = (/** @type {string} */ id) => /** @type {HTMLElement} */ (document.getElementById(id));
  let lastTyping = 0;

  form.addEventListener("change", (e) => {
    const t = /** @type {HTMLInputElement} */ (e.target);
    switch (t.name) {
      case "success": store.setForm({ success: t.value === "true" }); break;
      case "score": store.setForm({ score: Number(t.value) }); break;
      case "failure_cause": store.setForm({ failure_cause: t.value || null }); break;
      case "borderline": store.setForm({ borderline: t.checked }); break;
      case "confidence": store.setForm({ confidence: Number(t.value) }); break;
      case "difficulty": store.setForm({ difficulty: Number(t.value) }); break;
      default: break;
    }
  });
  form.addEventListener("input", (e) => {
    const t = /** @type {HTMLInputElement} */ (e.target);
    if (t.name === "instruction") {
      // One undo step per pause in typing, not per key.
      const now = performance.now();
      if (now - lastTyping > 1000) store.snapshot();
      lastTyping = now;
      store.doc.form.instruction = t.value;
      store.emit("form");
    } else if (t.name === "score" || t.name === "confidence" || t.name === "difficulty") {
      show();
    }
  });

  function show() {
    const f = store.doc.form;
    for (const r of form.querySelectorAll("input[name=success]")) {
      const radio = /** @type {HTMLInputElement} */ (r);
      radio.checked = f.success !== null && radio.value === String(f.success);
    }
    const score = el("score");
    if (document.activeElement !== score) score.value = String(f.score);
    out("score-out").textContent = score.value;
    out("score-band").textContent = scoreBand(Number(score.value));
    const cause = /** @type {HTMLSelectElement} */ (/** @type {unknown} */ (el("failure_cause")));
    cause.value = f.failure_cause ?? "";
    cause.disabled = f.success !== false;
    el("borderline").checked = f.borderline;
    for (const n of /** @type {const} */ (["confidence", "difficulty"])) {
      const input = el(n);
      if (document.activeElement !== input) input.value = String(f[n]);
      out(`${n}-out`).textContent = Number(input.value).toFixed(2);
    }
    const ins = /** @type {HTMLTextAreaElement} */ (/** @type {unknown} */ (el("instruction")));
    if (document.activeElement !== ins) ins.value = f.instruction;
    const warn = out("instruction-warnings");
    warn.textContent = f.instruction.trim() && f.instruction.trim().split(/\s+/).length < 4
      ? "Very short: name the object with at least two attributes (colour, shape, material, size)."
      : "";
  }

  const segList = /** @type {HTMLElement} */ (document.getElementById("segment-list"));
  const evList = /** @type {HTMLElement} */ (document.getElementById("event-list"));

  /**
   * @param {string} text
   * @param {number} frame
   * @param {() => void} onDelete
   */
  function item(text, frame, onDelete) {
    const li = document.createElement("li");
    const go = document.createElement("button");
    go.type = "button";
    go.className = "link";
    go.textContent = text;
    go.addEventListener("click", () => store.seek(frame, "seek"));
    const del = document.createElement("button");
    del.type = "button";
    del.className = "link danger";
    del.textContent = "delete";
    del.setAttribute("aria-label", `delete ${text}`);
    del.addEventListener("click", onDelete);
    li.append(go, del);
    return li;
  }

  function marks() {
    segList.replaceChildren(
      ...store.doc.segments.map((s) =>
        item(`${s.arm ? s.arm + " " : ""}${s.phase} [${s.start_frame}, ${s.end_frame})`, s.start_frame, () => store.removeSegment(s))),
    );
    evList.replaceChildren(
      ...store.doc.events.map((e) =>
        item(`${e.type.replace("_", " ")} @ ${e.frame}${e.arm ? " " + e.arm : ""}`, e.frame, () => store.deleteEvent(e))),
    );
  }

  store.subscribe((why) => {
    if (why === "form" || why === "doc") show();
    if (why === "doc") marks();
  });
  show();
  marks();
}
