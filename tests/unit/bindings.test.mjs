// Unit tests (node --test) for the annotate page's "go to frame" parsing: a whole frame number
// inside the episode is taken, everything else is refused with the range to type.
import { test } from "node:test";
import assert from "node:assert/strict";
import { parseFrame } from "../../static/js/annotate/bindings.js";

test("a whole frame inside the episode is taken, as typed", () => {
  assert.deepEqual(parseFrame("0", 60), { frame: 0 });
  assert.deepEqual(parseFrame(" 59 ", 60), { frame: 59 });
  assert.deepEqual(parseFrame("007", 60), { frame: 7 });
});

test("anything else is refused with the range, never clamped", () => {
  for (const text of ["60", "12055", "-1", "1.5", "1e3", "abc", ""]) {
    const r = parseFrame(text, 60);
    assert.ok("error" in r, `${JSON.stringify(text)} refused`);
    assert.match(/** @type {{error: string}} */ (r).error, /0 to 59/);
  }
  assert.deepEqual(parseFrame("12055", 60), { error: "12055 is past the last frame; type a frame from 0 to 59" });
});
