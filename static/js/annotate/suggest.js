// @ts-check
/**
 * The detectors' suggestions on the annotate page, shown only when the protocol lets tier-2
 * annotators see them (`detectors.suggestions_for_annotators`; the API refuses otherwise).
 * Suggested events and phase starts are drawn on the timeline as dashed ghosts with their
 * confidence (`drawSuggestions`) and listed in the side panel; `A` accepts the pending one
 * nearest the playhead in the active lane, `Shift+A` all pending ones, each click on a row's
 * Accept that one. Accepting dispatches the store's `accept` command, which marks the normal
 * event or starts the normal segment (one undo step), so the annotator moves it like any mark.
 * A suggestion is pending while the document has nothing of its kind in its lane (no event of
 * the type, no segment of the phase): accepting all never overrides the annotator's own marks.
 */

/**
 * @typedef {{kind: "event", type: string, frame: number, arm: string | null, confidence: number}
 *   | {kind: "phase", phase: string, frame: number, arm: string | null, confidence: number}} Suggestion
 * @typedef {{success: boolean, confidence: number, source: string, reason: string | null}} SuccessHint
 * @typedef {{readonly segments: readonly {phase: string, arm: string | null}[],
 *   readonly events: readonly {type: string, arm: string | null}[]}} Marks  what `pending` reads of a document
 * @typedef {{events: {type: string, frame: number, arm: string | null, confidence: number}[],
 *   segments: {phase: string, start_frame: number, end_frame: number, arm: string | null, confidence: number}[],
 *   success: SuccessHint | null}} SuggestionsBody  what `GET /api/v1/assignments/{id}/suggestions` answers
 */

/**
 * The API's answer as one list: events, then phase starts, each in frame order.
 * @param {SuggestionsBody} body
 * @returns {Suggestion[]}
 */
export function suggestionList(body) {
  /** @type {Suggestion[]} */
  const events = body.events.map((e) => ({ kind: "event", type: e.type, frame: e.frame, arm: e.arm ?? null, confidence: e.confidence }));
  /** @type {Suggestion[]} */
  const phases = body.segments.map((s) =>
    ({ kind: "phase", phase: s.phase, frame: s.start_frame, arm: s.arm ?? null, confidence: s.confidence }));
  return [...events, ...phases];
}

/**
 * Whether a suggestion still waits: the document has no event of its type (phase: no segment
 * of its phase) in its lane.
 * @param {Marks} doc
 * @param {Suggestion} s
 */
export function pending(doc, s) {
  if (s.kind === "event") return !doc.events.some((e) => e.type === s.type && e.arm === s.arm);
  return !doc.segments.some((g) => g.phase === s.phase && g.arm === s.arm);
}

/**
 * The pending suggestion of lane `arm` nearest frame `k` (a tie goes to an event, then to
 * the earlier frame), or null.
 * @param {Suggestion[]} list
 * @param {Marks} doc
 * @param {number} k
 * @param {string | null} arm
 */
export function nearest(list, doc, k, arm) {
  /** @type {Suggestion | null} */
  let best = null;
  for (const s of list) {
    if (s.arm !== arm || !pending(doc, s)) continue;
    const d = Math.abs(s.frame - k);
    const bd = best ? Math.abs(best.frame - k) : Infinity;
    // On a tie: an event before a phase start, then the earlier frame.
    const better = best && d === bd
      && ((s.kind === "event" && best.kind !== "event") || (s.kind === best.kind && s.frame < best.frame));
    if (d < bd || better) best = s;
  }
  return best;
}

/**
 * The store command accepting `list`.
 * @param {Suggestion[]} list
 * @returns {import("./commands.js").Command}
 */
export function acceptCommand(list) {
  return {
    type: "accept",
    events: list.flatMap((s) => (s.kind === "event" ? [{ type: s.type, frame: s.frame, arm: s.arm }] : [])),
    phases: list.flatMap((s) => (s.kind === "phase" ? [{ phase: s.phase, frame: s.frame, arm: s.arm }] : [])),
  };
}

/**
 * A suggestion in words ("first contact @ 31 · 95%").
 * @param {Suggestion} s
 */
export function describe(s) {
  const what = s.kind === "event" ? s.type.replace("_", " ") : `${s.phase} starts`;
  return `${what} @ ${s.frame}${s.arm ? " " + s.arm : ""} · ${Math.round(s.confidence * 100)}%`;
}

/** @type {Record<string, string>} */
const EVENT_COLOUR = { first_contact: "#d62728", stable_grasp: "#2ca02c", release: "#1f77b4" };
/** @type {Record<string, string>} */
const SHORT = { first_contact: "C", stable_grasp: "G", release: "R" };

/**
 * Which pending suggestions get their label on the timeline: each (in frame order, per row)
 * when it fits before the next one's mark, so that close ones never overlap (their rows in the
 * side panel still list them). The same rule as the event labels (`timeline.js`).
 * @param {Suggestion[]} row  one lane's phase starts, or the events, pending only
 * @param {(s: Suggestion) => number} xOf  the mark's x
 * @param {(s: Suggestion) => string} text
 * @param {(text: string) => number} measure
 * @param {number} width
 * @returns {Map<Suggestion, string>}
 */
export function fittingLabels(row, xOf, text, measure, width) {
  const sorted = [...row].sort((a, b) => a.frame - b.frame);
  /** @type {Map<Suggestion, string>} */
  const out = new Map();
  sorted.forEach((s, i) => {
    const next = i + 1 < sorted.length ? xOf(sorted[i + 1]) : width + 60;
    const t = text(s);
    if (xOf(s) + 4 + measure(t) + 6 <= next) out.set(s, t);
  });
  return out;
}

/**
 * Draws the suggestions on the timeline's canvas: a dashed line through the lane at a phase
 * start, a dashed hollow triangle under the event row's marks; the pending ones labelled with
 * a "?" and their confidence (where the label fits), the ones already dealt with fainter and
 * unlabelled (the annotator's own mark carries the label).
 * @param {CanvasRenderingContext2D} ctx
 * @param {Suggestion[]} list
 * @param {Marks} doc
 * @param {{x: (k: number) => number, width: number, lanes: (string | null)[], laneTop: (i: number) => number,
 *   laneH: number, eventsTop: number, eventsH: number}} g
 */
export function drawSuggestions(ctx, list, doc, g) {
  ctx.save();
  ctx.font = "10px system-ui, sans-serif";
  ctx.lineWidth = 1.5;
  const measure = (/** @type {string} */ t) => ctx.measureText(t).width;
  const pct = (/** @type {Suggestion} */ s) => `${Math.round(s.confidence * 100)}%`;
  const open = list.filter((s) => pending(doc, s));
  const phaseX = (/** @type {Suggestion} */ s) => g.x(s.frame);
  const eventX = (/** @type {Suggestion} */ s) => g.x(s.frame + 0.5);
  /** @type {Map<Suggestion, string>} */
  const labels = new Map();
  for (const arm of g.lanes) {
    const row = open.filter((s) => s.kind === "phase" && s.arm === arm);
    const text = (/** @type {Suggestion} */ s) => `${s.kind === "phase" ? s.phase : ""}? ${pct(s)}`;
    for (const [s, t] of fittingLabels(row, phaseX, text, measure, g.width)) labels.set(s, t);
  }
  const short = (/** @type {Suggestion} */ s) => (s.kind === "event" ? SHORT[s.type] ?? s.type[0].toUpperCase() : "");
  const evText = (/** @type {Suggestion} */ s) => `${short(s)}? ${pct(s)}`;
  for (const [s, t] of fittingLabels(open.filter((s) => s.kind === "event"), eventX, evText, measure, g.width)) {
    labels.set(s, t);
  }
  for (const s of list) {
    ctx.globalAlpha = pending(doc, s) ? 1 : 0.35;
    ctx.setLineDash([4, 3]);
    const label = labels.get(s);
    if (s.kind === "phase") {
      const i = g.lanes.indexOf(s.arm);
      const x = phaseX(s);
      if (i < 0 || x < -40 || x > g.width + 2) continue;
      const top = g.laneTop(i);
      ctx.strokeStyle = "#111";
      ctx.beginPath();
      ctx.moveTo(x + 0.5, top + 1);
      ctx.lineTo(x + 0.5, top + g.laneH - 1);
      ctx.stroke();
      if (!label) continue;
      ctx.setLineDash([]);
      ctx.fillStyle = "rgba(255, 255, 255, 0.9)";
      ctx.fillRect(x + 2, top + 2, measure(label) + 6, 12);
      ctx.fillStyle = "#111";
      ctx.fillText(label, x + 5, top + 11);
    } else {
      const x = eventX(s);
      if (x < -10 || x > g.width + 10) continue;
      const y = g.eventsTop + g.eventsH - 2;
      ctx.strokeStyle = EVENT_COLOUR[s.type] ?? "#555";
      ctx.fillStyle = "rgba(255, 255, 255, 0.9)";
      ctx.beginPath();
      ctx.moveTo(x, y - 9);
      ctx.lineTo(x - 6, y);
      ctx.lineTo(x + 6, y);
      ctx.closePath();
      ctx.fill();
      ctx.stroke();
      if (!label) continue;
      ctx.fillStyle = "#333";
      ctx.fillText(label, x + 8, y);
    }
  }
  ctx.restore();
}
