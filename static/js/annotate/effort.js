// @ts-check
/**
 * Time per annotation type: which part of the record a command works on. The view analytics
 * give the active time up to a change to the type it changed (watching until a boundary is
 * marked is segment time), and what is left at Submit to `review`.
 */

/** @typedef {"success" | "partial_credit" | "segments" | "events" | "language" | "other" | "review"} EffortType */

/** Every type, as the heartbeat's `type_ms` names them. */
export const EFFORT_TYPES = /** @type {const} */ (["success", "partial_credit", "segments", "events", "language", "other", "review"]);

/** @type {Record<string, EffortType>} the form fields' types */
const FORM_FIELDS = {
  success: "success", failure_cause: "success", borderline: "success",
  score: "partial_credit", instruction: "language",
};

/**
 * The type a document-changing command works on; null for one that is no work (a restored draft).
 * @param {import("./commands.js").Command | null} cmd
 * @returns {EffortType | null}
 */
export function effortType(cmd) {
  switch (cmd?.type) {
    case "startPhase": case "split": case "deleteSegment": case "removeSegment": case "trim": case "moveBoundary":
      return "segments";
    case "markEvent": case "moveEvent": case "deleteEvent":
      return "events";
    case "accept":
      // Accepted suggestions: events when only events were, else segments (accept-all).
      return cmd.phases.length ? "segments" : "events";
    case "typeInstruction":
      return "language";
    case "setForm": {
      const keys = Object.keys(cmd.patch);
      return keys.length === 1 ? FORM_FIELDS[keys[0]] ?? "other" : "other";
    }
    case "undo": case "redo":
      return "other";
    default:
      return null;
  }
}
