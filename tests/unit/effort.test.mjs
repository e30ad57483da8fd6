// Which annotation type each edit works on (the dashboard's time per annotation type).
import { test } from "node:test";
import assert from "node:assert/strict";
import { effortType, EFFORT_TYPES } from "../../static/js/annotate/effort.js";

test("edits map to the annotation type they change", () => {
  const seg = { phase: "reach", start_frame: 0, end_frame: 5, arm: null };
  const ev = { type: "release", frame: 3, arm: null };
  /** @type {[any, string | null][]} */
  const cases = [
    [{ type: "startPhase", phase: "grasp" }, "segments"],
    [{ type: "split" }, "segments"],
    [{ type: "trim", edge: "end" }, "segments"],
    [{ type: "moveBoundary", segment: seg, edge: "end", frame: 4, record: true }, "segments"],
    [{ type: "removeSegment", segment: seg }, "segments"],
    [{ type: "markEvent", event: "release" }, "events"],
    [{ type: "moveEvent", event: ev, frame: 4, record: false }, "events"],
    [{ type: "deleteEvent", event: ev }, "events"],
    [{ type: "typeInstruction", text: "pick", at: 0 }, "language"],
    [{ type: "setForm", patch: { instruction: "pick" } }, "language"],
    [{ type: "setForm", patch: { success: true } }, "success"],
    [{ type: "setForm", patch: { failure_cause: "grasp" } }, "success"],
    [{ type: "setForm", patch: { score: 40 } }, "partial_credit"],
    [{ type: "setForm", patch: { confidence: 0.5 } }, "other"],
    [{ type: "setForm", patch: { success: true, score: 90 } }, "other"],
    [{ type: "undo" }, "other"],
    [{ type: "load", draft: {} }, null],
    [{ type: "seek", frame: 3 }, null],
    [null, null],
  ];
  for (const [cmd, want] of cases) assert.equal(effortType(cmd), want, JSON.stringify(cmd));
  for (const [, want] of cases) if (want) assert.ok(EFFORT_TYPES.includes(/** @type {any} */ (want)), want);
});
