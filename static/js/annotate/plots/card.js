// @ts-check
/**
 * The DOM around the charts: the plots' toolbar, and each chart's card (a head with the title
 * as its collapse button, meta, status, sample line and move buttons; a body with the plot area
 * and a legend with a toggle button and a value per channel). Text from
 * data is only ever set with `textContent`; nothing inline (the page has a strict CSP).
 */

/**
 * @typedef {import("./channels.js").ChannelSpec & {toggle: HTMLButtonElement, value: HTMLElement}} Channel
 */

/**
 * @template {keyof HTMLElementTagNameMap} K
 * @param {K} tag
 * @param {string} [className]
 * @param {string} [text]
 * @returns {HTMLElementTagNameMap[K]}
 */
export function el(tag, className, text) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  if (text !== undefined) node.textContent = text;
  return node;
}

/**
 * The toolbar: a button per action, then the range label.
 * @param {[string, string, () => void][]} actions  text, accessible label, action
 * @returns {{toolbar: HTMLElement, rangeEl: HTMLElement}}
 */
export function buildToolbar(actions) {
  const toolbar = el("div", "plots-toolbar");
  toolbar.setAttribute("role", "group");
  toolbar.setAttribute("aria-label", "Plot time range");
  for (const [text, label, action] of actions) {
    const b = el("button", "plots-btn", text);
    b.type = "button";
    b.title = label;
    b.setAttribute("aria-label", label);
    b.addEventListener("click", action);
    toolbar.append(b);
  }
  const rangeEl = el("span", "plots-range");
  toolbar.append(rangeEl);
  return { toolbar, rangeEl };
}

let bodies = 0;

/**
 * The card, appended to `ctx.list`: its head (the title as a collapse button, meta, status,
 * sample, move up / down) and its body (the plot area and the legend: a toggle button per
 * channel, its value beside it, and All/None for more than two channels).
 * @param {import("./channels.js").StreamInfo} stream
 * @param {string} title
 * @param {import("./channels.js").ChannelSpec[]} specs
 * @param {{list: HTMLElement}} ctx
 */
export function buildCard(stream, title, specs, ctx) {
  const names = Array.isArray(stream.channel_names) ? stream.channel_names : [];
  const card = el("section", `plot-card kind-${String(stream.kind ?? "other").replace(/[^a-z_]/gi, "")}`);
  card.setAttribute("aria-label", title);
  const head = el("div", "plot-head");
  // The title is the collapse button (a collapsed card keeps just this row); the move buttons
  // and dragging the head reorder the stack (`stack.js` wires them).
  const heading = el("h3", "plot-title");
  const toggle = el("button", "plot-toggle");
  toggle.type = "button";
  toggle.setAttribute("aria-expanded", "true");
  toggle.title = `Collapse or expand ${title}`;
  toggle.append(el("span", "plot-chevron"), el("span", "plot-title-text", title));
  heading.append(toggle);
  head.append(heading);
  const meta = [stream.name];
  if (stream.rate_hz) meta.push(`${Number(stream.rate_hz).toFixed(stream.rate_hz >= 10 ? 0 : 1)} Hz`);
  meta.push(`${names.length} channel${names.length === 1 ? "" : "s"}`);
  head.append(el("span", "plot-meta", meta.join(" · ")));
  const statusEl = el("span", "plot-status", "loading…");
  const sampleEl = el("span", "plot-sample", "");
  const moves = el("span", "plot-move");
  moves.setAttribute("role", "group");
  moves.setAttribute("aria-label", `Position of ${title}`);
  const [up, down] = /** @type {[string, string][]} */ ([["↑", "up"], ["↓", "down"]]).map(([text, dir]) => {
    const b = el("button", "plots-btn plots-btn-small", text);
    b.type = "button";
    b.title = `Move ${title} ${dir}`;
    b.setAttribute("aria-label", `Move ${title} ${dir}`);
    moves.append(b);
    return b;
  });
  head.append(statusEl, sampleEl, moves);
  const body = el("div", "plot-body");
  body.id = `plot-body-${++bodies}`;
  toggle.setAttribute("aria-controls", body.id);
  const plotEl = el("div", "plot-canvas");
  plotEl.setAttribute("role", "img");
  plotEl.setAttribute("aria-label", `${title} over time; the values at the current frame are listed below`);
  const legend = el("div", "plot-legend");
  legend.setAttribute("role", "group");
  legend.setAttribute("aria-label", `Channels of ${title}`);
  body.append(plotEl, legend);
  card.append(head, body);
  ctx.list.append(card);
  /** @type {Channel[]} */
  const channels = specs.map((spec) => {
    const item = el("span", "plot-chan-item");
    const toggle = el("button", "plot-chan");
    toggle.type = "button";
    toggle.setAttribute("aria-pressed", "true");
    toggle.title = spec.mag
      ? "|F| = √(fx² + fy² + fz²); when downsampled, bounds from the per-axis min/max. Click to show or hide"
      : `Show or hide ${spec.name}`;
    const swatch = el("span", spec.dash ? "plot-swatch is-dashed" : "plot-swatch");
    swatch.style.borderColor = spec.color;
    toggle.append(swatch, el("span", "plot-chan-name", spec.name));
    const value = el("span", "plot-chan-value", "—");
    item.append(toggle, value);
    legend.append(item);
    return { ...spec, toggle, value };
  });
  return { card, head, toggle, up, down, body, statusEl, sampleEl, plotEl, legend, channels };
}

/**
 * @param {Channel} channel
 * @param {boolean} on
 */
export function setChannel(channel, on) {
  channel.on = on;
  channel.toggle.setAttribute("aria-pressed", String(on));
}
