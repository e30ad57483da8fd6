// @ts-check
/**
 * The episode form and the lists of marks, bound to the store both ways: inputs dispatch
 * commands (`setForm`, `typeInstruction`, `seek`, `removeSegment`, `deleteEvent`), and the
 * fields are redrawn from the store when a `Change` says the document changed.
 */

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
  // The protocol's vocabulary (all its words) and its custom metadata fields.
  const vocab = store.protocol.vocabulary ?? {};
  /** @type {Set<string>} */
  const known = new Set();
  const addWords = (/** @type {unknown} */ list) => {
    if (Array.isArray(list)) for (const x of list) for (const w of String(x).toLowerCase().split(/\s+/)) known.add(w);
  };
  for (const key of ["colours", "materials", "shapes", "spatial", "other"]) addWords(vocab[key]);
  addWords((vocab.objects ?? []).map((/** @type {any} */ o) => o.name));
  for (const [verb, syn] of Object.entries(vocab.verbs ?? {})) {
    addWords([verb]);
    addWords(syn);
  }
  /** @type {(HTMLInputElement | HTMLSelectElement)[]} */
  const metaInputs = [];
  const metaRoot = /** @type {HTMLElement} */ (document.getElementById("metadata-fields"));
  for (const field of store.protocol.metadata_fields ?? []) {
    const label = document.createElement("label");
    label.textContent = field.name + (field.required ? " *" : "");
    /** @type {HTMLInputElement | HTMLSelectElement} */
    let input;
    if (field.type === "choice") {
      const sel = document.createElement("select");
      sel.append(new Option("—", ""), ...field.allowed.map((/** @type {string} */ a) => new Option(a, a)));
      input = sel;
    } else {
      const i = document.createElement("input");
      i.type = field.type === "number" ? "number" : field.type === "boolean" ? "checkbox" : "text";
      input = i;
    }
    input.name = field.name;
    input.dataset.meta = field.type;
    label.append(input);
    metaRoot.append(label);
    metaInputs.push(input);
    input.addEventListener("change", () => {
      const m = { ...store.doc.form.metadata };
      const i = /** @type {HTMLInputElement} */ (input);
      const v = field.type === "boolean" ? i.checked : field.type === "number" ? (i.value === "" ? null : Number(i.value)) : i.value;
      if (v === null || v === "") delete m[field.name];
      else m[field.name] = v;
      store.dispatch({ type: "setForm", patch: { metadata: m } });
    });
  }
  const out = (/** @type {string} */ id) => /** @type {HTMLElement} */ (document.getElementById(id));
  form.addEventListener("change", (e) => {
    const t = /** @type {HTMLInputElement} */ (e.target);
    /** @type {Partial<import("./doc.js").Form> | null} */
    let patch = null;
    switch (t.name) {
      case "success": patch = { success: t.value === "true" }; break;
      case "score": patch = { score: Number(t.value) }; break;
      case "failure_cause": patch = { failure_cause: t.value || null }; break;
      case "borderline": patch = { borderline: t.checked }; break;
      case "confidence": patch = { confidence: Number(t.value) }; break;
      case "difficulty": patch = { difficulty: Number(t.value) }; break;
      default: break;
    }
    if (patch) store.dispatch({ type: "setForm", patch });
  });
  // The recording's task text, offered as the instruction: one click, one undo step.
  const useTask = /** @type {HTMLButtonElement | null} */ (form.querySelector("#use-task"));
  useTask?.addEventListener("click", () => {
    store.dispatch({ type: "setForm", patch: { instruction: useTask.dataset.task ?? "" } });
  });
  form.addEventListener("input", (e) => {
    const t = /** @type {HTMLInputElement} */ (e.target);
    if (t.name === "instruction") {
      // The store joins quick typing into one undo step.
      store.dispatch({ type: "typeInstruction", text: t.value, at: performance.now() });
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
    // Unset: the slider sits in the middle, dimmed, and says "not set" until moved.
    const score = el("score");
    const scoreSet = f.score !== null || document.activeElement === score;
    if (document.activeElement !== score && f.score !== null) score.value = String(f.score);
    score.classList.toggle("unset", !scoreSet);
    out("score-out").textContent = scoreSet ? score.value : "not set";
    out("score-band").textContent = scoreSet ? scoreBand(Number(score.value)) : "move the slider (P, then arrows)";
    const cause = /** @type {HTMLSelectElement} */ (/** @type {unknown} */ (el("failure_cause")));
    cause.value = f.failure_cause ?? "";
    cause.disabled = f.success !== false;
    el("borderline").checked = f.borderline;
    for (const n of /** @type {const} */ (["confidence", "difficulty"])) {
      const input = el(n);
      const v = f[n];
      const set = v !== null || document.activeElement === input;
      if (document.activeElement !== input && v !== null) input.value = String(v);
      input.classList.toggle("unset", !set);
      out(`${n}-out`).textContent = set ? Number(input.value).toFixed(2) : "not set";
    }
    const ins = /** @type {HTMLTextAreaElement} */ (/** @type {unknown} */ (el("instruction")));
    if (document.activeElement !== ins) ins.value = f.instruction;
    const warn = out("instruction-warnings");
    const words = f.instruction.toLowerCase().split(/[^\p{L}\p{N}]+/u).filter(Boolean);
    const unknown = known.size ? words.filter((w) => !known.has(w) && !/^\d+$/.test(w)) : [];
    warn.textContent = f.instruction.trim() && words.length < 4
      ? "Very short: name the object with at least two attributes (colour, shape, material, size)."
      : unknown.length ? `Outside the project vocabulary: ${[...new Set(unknown)].join(", ")}` : "";
    for (const input of metaInputs) {
      const v = f.metadata[input.name];
      if (input instanceof HTMLInputElement && input.type === "checkbox") input.checked = v === true;
      else if (document.activeElement !== input) input.value = v === undefined || v === null ? "" : String(v);
    }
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
    go.addEventListener("click", () => store.dispatch({ type: "seek", frame }));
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
        item(`${s.arm ? s.arm + " " : ""}${s.phase} [${s.start_frame}, ${s.end_frame})`, s.start_frame, () => store.dispatch({ type: "removeSegment", segment: s }))),
    );
    evList.replaceChildren(
      ...store.doc.events.map((e) =>
        item(`${e.type.replace("_", " ")} @ ${e.frame}${e.arm ? " " + e.arm : ""}`, e.frame, () => store.dispatch({ type: "deleteEvent", event: e }))),
    );
  }

  store.subscribe((c) => {
    if (c.docChanged) show();
    if (c.marksChanged) marks();
  });
  show();
  marks();
}
