// Unit tests (node --test, no browser) for the plot stack's pure parts: the saved order and
// collapsed charts read back whatever storage holds, a saved order applied to an episode's
// streams (unknown names dropped, new streams at their default place), and moves; and which
// streams a protocol puts first.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readPrefs, writePrefs, arrange, moved } from "../../static/js/annotate/plots/stack.js";
import { orderStreams, protocolKinds } from "../../static/js/annotate/plots/channels.js";

/** A Storage stand-in over a Map. */
function memory() {
  const m = new Map();
  return {
    getItem: (/** @type {string} */ k) => (m.has(k) ? m.get(k) : null),
    setItem: (/** @type {string} */ k, /** @type {string} */ v) => void m.set(k, String(v)),
  };
}

test("preferences round-trip per key; junk, other keys and no storage read as none", () => {
  const s = memory();
  writePrefs(s, "cairn.plots.project.1", { order: ["ft", "gripper"], collapsed: ["joints"] });
  assert.deepEqual(readPrefs(s, "cairn.plots.project.1"), { order: ["ft", "gripper"], collapsed: ["joints"] });
  assert.deepEqual(readPrefs(s, "cairn.plots.project.2"), { order: [], collapsed: [] }, "per project");
  s.setItem("bad", "{not json");
  assert.deepEqual(readPrefs(s, "bad"), { order: [], collapsed: [] });
  s.setItem("odd", JSON.stringify({ order: ["a", 3, null, "b"], collapsed: "a" }));
  assert.deepEqual(readPrefs(s, "odd"), { order: ["a", "b"], collapsed: [] });
  assert.deepEqual(readPrefs(null, "x"), { order: [], collapsed: [] });
  assert.deepEqual(readPrefs(s, null), { order: [], collapsed: [] }, "no key: nothing kept");
  const throwing = { getItem: () => { throw new Error("denied"); }, setItem: () => { throw new Error("full"); } };
  assert.deepEqual(readPrefs(throwing, "k"), { order: [], collapsed: [] });
  assert.doesNotThrow(() => writePrefs(throwing, "k", { order: [], collapsed: [] }));
});

test("a saved order applies to the episode's streams; new ones keep their default place", () => {
  const defaults = ["ft", "gripper", "joints", "vel"];
  assert.deepEqual(arrange(defaults, []), defaults);
  assert.deepEqual(arrange(defaults, ["vel", "joints", "gripper", "ft"]), ["vel", "joints", "gripper", "ft"]);
  assert.deepEqual(arrange(defaults, ["gripper", "gone", "ft", "gripper"]), ["gripper", "ft", "joints", "vel"],
    "unknown and repeated names dropped; joints and vel follow ft as by default");
  assert.deepEqual(arrange(defaults, ["joints"]), ["ft", "gripper", "joints", "vel"]);
  assert.deepEqual(arrange(["a", "b", "c"], ["c", "b"]), ["a", "c", "b"], "a stream first by default stays first");
});

test("moves: up and down stop at the ends; a drop goes before a card or last", () => {
  const order = ["a", "b", "c", "d"];
  assert.deepEqual(moved(order, "c", { by: -1 }), ["a", "c", "b", "d"]);
  assert.deepEqual(moved(order, "c", { by: 1 }), ["a", "b", "d", "c"]);
  assert.deepEqual(moved(order, "a", { by: -1 }), order);
  assert.deepEqual(moved(order, "d", { by: 1 }), order);
  assert.deepEqual(moved(order, "d", { before: "a" }), ["d", "a", "b", "c"]);
  assert.deepEqual(moved(order, "a", { before: "d" }), ["b", "c", "a", "d"]);
  assert.deepEqual(moved(order, "a", { before: null }), ["b", "c", "d", "a"]);
  assert.deepEqual(moved(order, "x", { by: 1 }), order, "an unknown name moves nothing");
  assert.deepEqual(order, ["a", "b", "c", "d"], "the input is not changed");
});

test("a protocol with contact, grasp or release events puts force/torque and the gripper first", () => {
  assert.deepEqual(protocolKinds({ events: ["first_contact", "stable_grasp", "release"] }), ["wrench", "gripper"]);
  assert.deepEqual(protocolKinds({ events: ["stable_grasp"] }), ["gripper", "wrench"]);
  assert.deepEqual(protocolKinds({ events: [] }), []);
  assert.deepEqual(protocolKinds(null), []);
  const streams = [
    { name: "joints", kind: "joint_position" }, { name: "vel", kind: "joint_velocity" },
    { name: "misc", kind: "temperature" }, { name: "gripper", kind: "gripper" }, { name: "ft", kind: "wrench" },
  ];
  assert.deepEqual(orderStreams(streams, protocolKinds({ events: ["first_contact", "release"] })).map((s) => s.stream.name),
    ["ft", "gripper", "joints", "vel", "misc"]);
  assert.deepEqual(orderStreams(streams).map((s) => s.stream.name), ["joints", "vel", "ft", "gripper", "misc"],
    "without a protocol's kinds: the fixed order");
});
