// Small SVG charts: horizontal bars with a spread (weights) and lines over answers (convergence).
// Both redraw themselves when their container changes width.

import { groupLabel, h } from "./dom.js";
import { weightBars } from "./records.js";

const NS = "http://www.w3.org/2000/svg";

/** Colour-blind-safe series colours (Okabe-Ito, yellow last: it is faint on white). */
export const SERIES_COLOURS = ["#0072b2", "#e69f00", "#009e73", "#d55e00", "#cc79a7", "#56b4e9", "#3d3d3d", "#b8a100"];
/** Dash patterns cycled with the colours, so lines differ by more than hue. */
export const SERIES_DASHES = ["", "6 3", "2 3", "9 3 2 3"];

export const seriesStyle = (i) => ({
  colour: SERIES_COLOURS[i % SERIES_COLOURS.length],
  dash: SERIES_DASHES[i % SERIES_DASHES.length],
});

function s(tag, attrs = {}, ...children) {
  const el = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== null && v !== undefined && v !== false) el.setAttribute(k, v);
  for (const c of children) if (c !== null && c !== undefined) el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return el;
}

const observed = new WeakMap();

function mount(el, render, config) {
  el.classList.add("chart");
  const draw = () => {
    const width = Math.max(200, Math.floor(el.clientWidth || 360));
    el.replaceChildren(render(width, config));
  };
  if (!observed.has(el)) {
    let lastWidth = 0;
    const ro = new ResizeObserver(() => {
      const w = Math.floor(el.clientWidth);
      if (w && Math.abs(w - lastWidth) > 2) {
        lastWidth = w;
        observed.get(el)();
      }
    });
    ro.observe(el);
  }
  observed.set(el, draw);
  draw();
}

function niceTicks(lo, hi, count = 5) {
  const span = hi - lo || 1;
  const raw = span / count;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((st) => st >= raw) || raw;
  const ticks = [];
  for (let t = Math.ceil(lo / step) * step; t <= hi + step * 1e-9; t += step) ticks.push(Math.round(t * 1e6) / 1e6);
  return ticks;
}

/**
 * Horizontal bars, one row per category and one bar per series, each with an optional spread
 * (± error) whisker.
 * @param {HTMLElement} el
 * @param {{categories: string[], series: {name: string, values: number[], errors?: number[], colour?: string}[],
 *          domain?: number[], format?: (v:number)=>string, label?: string}} config
 */
export function barChart(el, config) {
  mount(el, renderBars, config);
}

function renderBars(width, { categories, series, domain, format = (v) => v.toFixed(2), label = "Bar chart" }) {
  const nS = series.length;
  const barH = nS > 1 ? 9 : 14;
  const rowH = nS * barH + (nS > 1 ? 10 : 9);
  const labelW = Math.min(150, Math.round(width * 0.36));
  // One series: its values are printed in a column of their own on the right.
  const right = nS === 1 ? 46 : 12;
  const top = 4;
  const height = top + categories.length * rowH + 22;
  let lo = domain ? domain[0] : 0;
  let hi = domain ? domain[1] : 0;
  if (!domain) {
    for (const se of series) se.values.forEach((v, i) => {
      const e = (se.errors && se.errors[i]) || 0;
      lo = Math.min(lo, v - e);
      hi = Math.max(hi, v + e);
    });
    if (hi - lo < 1e-9) hi = lo + 1;
  }
  const x = (v) => labelW + ((Math.max(lo, Math.min(hi, v)) - lo) / (hi - lo)) * (width - labelW - right);
  const svg = s("svg", { class: "plot", viewBox: `0 0 ${width} ${height}`, width, height, role: "img", "aria-label": label });
  const grid = s("g", { class: "grid" });
  const axis = s("g", { class: "axis" });
  for (const t of niceTicks(lo, hi, width < 320 ? 3 : 5)) {
    grid.append(s("line", { x1: x(t), x2: x(t), y1: top, y2: height - 20 }));
    axis.append(s("text", { x: x(t), y: height - 6, "text-anchor": "middle" }, format(t).replace(/\.?0+$/, "") || "0"));
  }
  svg.append(grid, axis);
  categories.forEach((cat, ci) => {
    const y0 = top + ci * rowH + 4;
    const name = s("text", { x: labelW - 8, y: y0 + (nS * barH) / 2 + 4, "text-anchor": "end" }, truncate(cat, Math.floor(labelW / 6.4)));
    name.append(s("title", {}, cat));
    svg.append(name);
    series.forEach((se, si) => {
      const v = se.values[ci];
      if (v === null || v === undefined) return;
      const y = y0 + si * barH;
      const x0 = x(Math.min(0, v));
      const x1 = x(Math.max(0, v));
      const colour = se.colour || SERIES_COLOURS[si % SERIES_COLOURS.length];
      const bar = s("rect", { x: x0, y, width: Math.max(1, x1 - x0), height: barH - 2, rx: 2, fill: colour, opacity: 0.9 });
      const err = se.errors ? se.errors[ci] : null;
      bar.append(s("title", {}, `${se.name ? `${se.name} · ` : ""}${cat}: ${format(v)}${err ? ` ± ${format(err)}` : ""}`));
      svg.append(bar);
      if (err) {
        const cy = y + (barH - 2) / 2;
        svg.append(s("path", {
          d: `M${x(v - err)},${cy} H${x(v + err)} M${x(v - err)},${cy - 3} v6 M${x(v + err)},${cy - 3} v6`,
          stroke: "#1f2933", "stroke-width": 1.2, fill: "none", opacity: 0.75,
        }));
      }
      if (nS === 1) {
        svg.append(s("text", { x: width - 2, y: y + barH / 2 + 2, "text-anchor": "end", class: "value" }, format(v)));
      }
    });
  });
  if (lo < 0 && hi > 0) svg.append(s("line", { class: "zero", x1: x(0), x2: x(0), y1: top, y2: height - 20 }));
  return svg;
}

/**
 * Learned weights (an API weights record: features, mean, std, uninformed) as bars with their
 * spread. Groups no answer can inform (every candidate has the same share of them) are marked,
 * so nobody reads meaning into their bars.
 */
export function weightsChart(el, weights, label = "Learned weights") {
  const bars = weightBars(weights, groupLabel);
  barChart(el, {
    categories: bars.categories,
    series: [{ name: "mean", values: bars.values, errors: bars.errors, colour: "#1d3b53" }],
    domain: [-1, 1],
    label,
  });
}

/**
 * Lines over a shared x axis (answers 1..n), with a legend below. A series may carry `spread`
 * (one ± value per point): drawn as a faint band around its line.
 * @param {HTMLElement} el
 * @param {{x: number[], series: {name: string, values: number[], spread?: number[], colour?: string, dash?: string}[],
 *          domain?: number[], xLabel?: string, yLabel?: string, label?: string, height?: number}} config
 */
export function lineChart(el, config) {
  mount(el, renderLines, config);
}

function renderLines(width, { x: xs, series, domain, xLabel = "", yLabel = "", label = "Line chart", height = 220 }) {
  const wrap = h("div", {});
  const left = 40;
  const right = 12;
  const top = 10;
  const bottom = xLabel ? 38 : 24;
  const all = series.flatMap((se) => se.values.flatMap((v, k) => {
    const sp = se.spread ? se.spread[k] : null;
    return sp ? [v - sp, v + sp] : [v];
  })).filter((v) => v !== null && v !== undefined && !Number.isNaN(v));
  let [lo, hi] = domain || [Math.min(0, ...all), Math.max(0, ...all)];
  if (hi - lo < 1e-9) hi = lo + 1;
  const xMin = xs.length ? xs[0] : 0;
  const xMax = xs.length > 1 ? xs[xs.length - 1] : xMin + 1;
  const px = (v) => left + ((v - xMin) / (xMax - xMin || 1)) * (width - left - right);
  const py = (v) => top + (1 - (v - lo) / (hi - lo)) * (height - top - bottom);
  const svg = s("svg", { class: "plot", viewBox: `0 0 ${width} ${height}`, width, height, role: "img", "aria-label": label });
  const grid = s("g", { class: "grid" });
  const axis = s("g", { class: "axis" });
  for (const t of niceTicks(lo, hi, 4)) {
    grid.append(s("line", { x1: left, x2: width - right, y1: py(t), y2: py(t) }));
    axis.append(s("text", { x: left - 6, y: py(t) + 4, "text-anchor": "end" }, String(t)));
  }
  const xticks = niceTicks(xMin, xMax, Math.max(2, Math.min(8, Math.floor((width - left) / 60)))).filter((t) => Number.isInteger(t));
  for (const t of xticks) axis.append(s("text", { x: px(t), y: height - bottom + 16, "text-anchor": "middle" }, String(t)));
  axis.append(s("line", { x1: left, x2: width - right, y1: height - bottom, y2: height - bottom }));
  if (xLabel) axis.append(s("text", { x: (left + width - right) / 2, y: height - 4, "text-anchor": "middle" }, xLabel));
  if (yLabel) axis.append(s("text", { x: 10, y: top + 2, "text-anchor": "start", transform: `rotate(90 10 ${top + 2})` }, yLabel));
  svg.append(grid, axis);
  if (lo < 0 && hi > 0) svg.append(s("line", { class: "zero", x1: left, x2: width - right, y1: py(0), y2: py(0) }));
  series.forEach((se, i) => {
    const style = seriesStyle(i);
    const colour = se.colour || style.colour;
    const dash = se.dash ?? style.dash;
    const pts = xs.map((xv, k) => [xv, se.values[k]]).filter(([, v]) => v !== null && v !== undefined);
    if (!pts.length) return;
    if (se.spread) {
      // The spread (mean ± std) as a faint band behind the line.
      const band = xs.map((xv, k) => [xv, se.values[k], se.spread[k]]).filter(([, v, sp]) => v !== null && v !== undefined && sp !== null && sp !== undefined);
      if (band.length > 1) {
        const clamp = (v) => Math.max(lo, Math.min(hi, v));
        const upper = band.map(([xv, v, sp], k) => `${k ? "L" : "M"}${px(xv).toFixed(1)},${py(clamp(v + sp)).toFixed(1)}`);
        const lower = [...band].reverse().map(([xv, v, sp]) => `L${px(xv).toFixed(1)},${py(clamp(v - sp)).toFixed(1)}`);
        svg.append(s("path", { d: `${upper.join(" ")} ${lower.join(" ")} Z`, fill: colour, opacity: 0.09, stroke: "none", class: "spread" }));
      }
    }
    const d = pts.map(([xv, v], k) => `${k ? "L" : "M"}${px(xv).toFixed(1)},${py(v).toFixed(1)}`).join(" ");
    const line = s("path", { d, fill: "none", stroke: colour, "stroke-width": 2, "stroke-dasharray": dash || null, "stroke-linejoin": "round", class: "series" });
    line.append(s("title", {}, se.name));
    svg.append(line);
    const [lx, lv] = pts[pts.length - 1];
    svg.append(s("circle", { cx: px(lx), cy: py(lv), r: 3, fill: colour }));
  });
  wrap.append(svg);
  if (series.length > 1) {
    wrap.append(h("ul", { class: "legend" }, series.map((se, i) => {
      const style = seriesStyle(i);
      const sw = s("svg", { width: 26, height: 10, "aria-hidden": "true" });
      sw.append(s("line", { x1: 1, y1: 5, x2: 25, y2: 5, stroke: se.colour || style.colour, "stroke-width": 2.5, "stroke-dasharray": (se.dash ?? style.dash) || null }));
      return h("li", {}, sw, se.name);
    })));
  }
  return wrap;
}

function truncate(text, n) {
  return text.length > n ? `${text.slice(0, Math.max(1, n - 1))}…` : text;
}
