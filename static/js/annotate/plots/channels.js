// @ts-check
/**
 * What the plots show, before any drawing: the order and titles of the charts, the channels of
 * each (the stream's own, plus a computed |F| per force/torque sensor) and the magnitude
 * arithmetic. Pure functions.
 */

/**
 * @typedef {{name: string, kind: string, channel_names?: string[], rate_hz?: number,
 *   sample_count?: number, value_type?: string}} StreamInfo
 * @typedef {{name: string, color: string, scale: string, dash: number[] | null, src: number,
 *   mag: number[] | null, on: boolean}} ChannelSpec
 *   `src`: the stream channel shown (-1 for a computed |F|); `mag`: the fx, fy, fz channels of a
 *   computed |F|. Series `1 + 2i` of a chart is channel i's exact values or minimum, `2 + 2i` its maximum.
 */

/** Kinds shown first, in this order (after the protocol's, see `protocolKinds`); every other stream follows. */
const GROUP_KINDS = ["joint_position", "joint_velocity", "wrench", "gripper"];
/**
 * The streams each mark is found on: contact and release on the force/torque trace, grasp and
 * release on the gripper's opening.
 * @type {Record<string, string[]>}
 */
const EVENT_KINDS = {
  first_contact: ["wrench"],
  stable_grasp: ["gripper", "wrench"],
  release: ["wrench", "gripper"],
};
/** @type {Record<string, string>} */
const KIND_LABELS = {
  joint_position: "Joint positions",
  joint_velocity: "Joint velocities",
  wrench: "Force / torque",
  gripper: "Gripper",
  ee_pose: "End-effector pose",
  action: "Action",
};
const PALETTE = [
  "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
  "#e377c2", "#17becf", "#bcbd22", "#393b79", "#637939", "#ad494a",
  "#6b6ecf", "#e7ba52", "#31a354", "#843c39",
];
const MAGNITUDE_COLORS = ["#2b3440", "#8a5a12", "#5a2f8e", "#0f5c4a"];

/**
 * The kinds of stream a protocol's marks are found on, to show first: force/torque and gripper
 * for a protocol with contact, grasp or release events (in the order its events need them);
 * none otherwise.
 * @param {{events?: string[]} | null | undefined} protocol
 * @returns {string[]}
 */
export function protocolKinds(protocol) {
  /** @type {string[]} */
  const kinds = [];
  const events = Array.isArray(protocol?.events) ? protocol.events : [];
  for (const ev of events) for (const k of EVENT_KINDS[ev] ?? []) if (!kinds.includes(k)) kinds.push(k);
  return kinds;
}

/**
 * The streams in chart order: the kinds in `first` (see `protocolKinds`), then joint
 * positions, joint velocities, force/torque, gripper, then the rest; each with its title: the
 * kind's label, with the stream's name when the kind has several streams; the stream's name for
 * kinds without a label.
 * @param {StreamInfo[]} streams
 * @param {string[]} [first]
 * @returns {{stream: StreamInfo, title: string}[]}
 */
export function orderStreams(streams, first = []) {
  const kinds = [...first, ...GROUP_KINDS.filter((k) => !first.includes(k))];
  /** @type {StreamInfo[]} */
  const ordered = [];
  for (const kind of kinds) ordered.push(...streams.filter((s) => s.kind === kind));
  ordered.push(...streams.filter((s) => !kinds.includes(s.kind)));
  /** @type {Record<string, number>} */
  const perKind = {};
  for (const s of ordered) perKind[s.kind] = (perKind[s.kind] ?? 0) + 1;
  return ordered.map((stream) => {
    const label = KIND_LABELS[stream.kind];
    const title = !label ? stream.name : perKind[stream.kind] > 1 ? `${label} — ${stream.name}` : label;
    return { stream, title };
  });
}

/**
 * Channels of a wrench stream: per-axis names like `fx`, `left_fx`, `force_x`, `tz`, `mx`.
 * @param {string} name
 * @returns {{prefix: string, torque: boolean, axis: string} | null}
 */
export function wrenchAxis(name) {
  const m = /^(.*?)[_.\s]?(f|t|m|force|torque)[_.]?([xyz])$/i.exec(name);
  if (!m) return null;
  const kind = m[2].toLowerCase();
  return { prefix: m[1], torque: kind !== "f" && kind !== "force", axis: m[3].toLowerCase() };
}

/**
 * The channels of one chart: the stream's own, then a computed |F| per F/T sensor with fx, fy
 * and fz. A wrench stream with both forces and torques puts the torques on a second scale.
 * @param {StreamInfo} stream
 * @returns {{specs: ChannelSpec[], twoScales: boolean}}
 */
export function channelSpecs(stream) {
  const names = Array.isArray(stream.channel_names) ? stream.channel_names : [];
  /** @type {ChannelSpec[]} */
  const specs = [];
  const isWrench = stream.kind === "wrench";
  const axes = names.map((n) => (isWrench ? wrenchAxis(n) : null));
  const hasForce = axes.some((a) => a && !a.torque);
  const hasTorque = axes.some((a) => a && a.torque);
  const twoScales = hasForce && hasTorque;
  names.forEach((name, i) => {
    const torque = Boolean(axes[i]?.torque);
    specs.push({
      name, color: PALETTE[i % PALETTE.length], scale: twoScales && torque ? "torque" : "y",
      dash: torque ? [5, 3] : null, src: i, mag: null, on: true,
    });
  });
  if (!isWrench) return { specs, twoScales };
  /** @type {Map<string, Record<string, number>>} */
  const sensors = new Map();
  axes.forEach((ax, i) => {
    if (!ax || ax.torque) return;
    const key = ax.prefix.toLowerCase();
    const entry = sensors.get(key) ?? {};
    entry[ax.axis] = i;
    entry.prefixIndex = entry.prefixIndex ?? i;
    sensors.set(key, entry);
  });
  let sensor = 0;
  for (const entry of sensors.values()) {
    if (entry.x === undefined || entry.y === undefined || entry.z === undefined) continue;
    const prefix = axes[entry.prefixIndex]?.prefix ?? "";
    specs.push({
      name: prefix ? `${prefix} |F|` : "|F|", color: MAGNITUDE_COLORS[sensor++ % MAGNITUDE_COLORS.length],
      scale: "y", dash: null, src: -1, mag: [entry.x, entry.y, entry.z], on: true,
    });
  }
  return { specs, twoScales };
}

/**
 * @param {number | null | undefined} x
 * @param {number | null | undefined} y
 * @param {number | null | undefined} z
 * @returns {number | null}
 */
export function norm3(x, y, z) {
  if (x === null || x === undefined || y === null || y === undefined || z === null || z === undefined) {
    return null;
  }
  return Math.sqrt(x * x + y * y + z * z);
}

/**
 * |F| per sample from the fx, fy, fz columns (null where any is missing).
 * @param {ArrayLike<number | null>[]} xyz
 * @param {number} n
 * @returns {(number | null)[]}
 */
export function magnitude(xyz, n) {
  const [x, y, z] = xyz;
  const out = new Array(n);
  for (let i = 0; i < n; i++) out[i] = norm3(x[i], y[i], z[i]);
  return out;
}

/**
 * Bounds of |F| over each bucket from the per-axis min/max: the largest |F| is at most the
 * norm of the per-axis largest magnitudes, the smallest at least that of the smallest ones
 * (0 on an axis whose range crosses zero).
 * @param {ArrayLike<number | null>[]} mins
 * @param {ArrayLike<number | null>[]} maxs
 * @param {number} n
 * @returns {[(number | null)[], (number | null)[]]}
 */
export function magnitudeBounds(mins, maxs, n) {
  const lo = new Array(n);
  const hi = new Array(n);
  for (let i = 0; i < n; i++) {
    let sLo = 0;
    let sHi = 0;
    let ok = true;
    for (let a = 0; a < 3; a++) {
      const mn = mins[a][i];
      const mx = maxs[a][i];
      if (mn === null || mn === undefined || mx === null || mx === undefined) {
        ok = false;
        break;
      }
      const big = Math.max(Math.abs(mn), Math.abs(mx));
      const small = mn <= 0 && mx >= 0 ? 0 : Math.min(Math.abs(mn), Math.abs(mx));
      sHi += big * big;
      sLo += small * small;
    }
    lo[i] = ok ? Math.sqrt(sLo) : null;
    hi[i] = ok ? Math.sqrt(sHi) : null;
  }
  return [lo, hi];
}
