// Building elements and formatting numbers, dates and names the same way on every page.

/**
 * Create an element: h("button", {class: "primary", onclick}, "Save").
 * Attributes starting with "on" become listeners; `dataset`/`style` objects are merged;
 * `false`/`null` attributes are left out; children may be strings, nodes, arrays or null.
 */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === false || value === null || value === undefined) continue;
    if (key.startsWith("on") && typeof value === "function") {
      el.addEventListener(key.slice(2).toLowerCase(), value);
    } else if (key === "dataset" || key === "style") {
      Object.assign(el[key], value);
    } else if (key === "class") {
      el.className = value;
    } else if (key in el && typeof value !== "string") {
      el[key] = value;
    } else {
      el.setAttribute(key, value === true ? "" : String(value));
    }
  }
  append(el, children);
  return el;
}

function append(el, children) {
  for (const child of children) {
    if (child === null || child === undefined || child === false) continue;
    if (Array.isArray(child)) append(el, child);
    else el.append(child instanceof Node ? child : String(child));
  }
}

/** Replace every child of `el` with `children`. */
export function replace(el, ...children) {
  el.replaceChildren();
  append(el, children);
  return el;
}

export const $ = (selector, root = document) => root.querySelector(selector);

/** "tree_bush" -> "tree bush": a group name as a person reads it. */
export function groupLabel(name) {
  return String(name).replace(/_/g, " ");
}

export function fmtNum(value, digits = 2) {
  if (value === null || value === undefined || Number.isNaN(value)) return "—";
  return Number(value).toFixed(digits);
}

export function fmtPct(fraction, digits = 0) {
  if (fraction === null || fraction === undefined || Number.isNaN(fraction)) return "—";
  return `${(100 * fraction).toFixed(digits)}%`;
}

export function fmtMetres(m) {
  if (m === null || m === undefined) return "—";
  return m >= 1000 ? `${(m / 1000).toFixed(2)} km` : `${m.toFixed(0)} m`;
}

export function fmtSeconds(s) {
  if (s === null || s === undefined || Number.isNaN(s)) return "—";
  if (s < 60) return `${s.toFixed(1)} s`;
  return `${Math.floor(s / 60)} min ${Math.round(s % 60)} s`;
}

/** "3 min ago" for a timestamp (ISO string or epoch seconds). */
export function fmtAgo(when, now = Date.now()) {
  const t = toMillis(when);
  if (t === null) return "—";
  const s = Math.max(0, (now - t) / 1000);
  if (s < 45) return "just now";
  if (s < 3600) return `${Math.round(s / 60)} min ago`;
  if (s < 86400) return `${Math.round(s / 3600)} h ago`;
  return new Date(t).toLocaleDateString(undefined, { year: "numeric", month: "short", day: "numeric" });
}

/** Milliseconds since the epoch of an ISO string, epoch seconds, or null. */
export function toMillis(when) {
  if (when === null || when === undefined || when === "") return null;
  if (typeof when === "number") return when > 1e12 ? when : when * 1000;
  // A timestamp without a zone is UTC on our server.
  const iso = /[zZ]|[+-]\d\d:?\d\d$/.test(when) ? when : `${when}Z`;
  const t = Date.parse(iso);
  return Number.isNaN(t) ? null : t;
}

export function median(values) {
  const v = values.filter((x) => x !== null && x !== undefined && !Number.isNaN(x)).sort((a, b) => a - b);
  if (!v.length) return null;
  const mid = v.length >> 1;
  return v.length % 2 ? v[mid] : (v[mid - 1] + v[mid]) / 2;
}

/** Offer `blob` as a download named `filename`. */
export function saveBlob(blob, filename) {
  const url = URL.createObjectURL(blob);
  const a = h("a", { href: url, download: filename });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

/** The little line swatch used in legends: solid or dashed, in a colour. */
export function lineSwatch(colour, dashed = false, width = 28) {
  const ns = "http://www.w3.org/2000/svg";
  const svg = document.createElementNS(ns, "svg");
  svg.setAttribute("width", width);
  svg.setAttribute("height", 10);
  svg.setAttribute("aria-hidden", "true");
  const line = document.createElementNS(ns, "line");
  Object.entries({ x1: 1, y1: 5, x2: width - 1, y2: 5, stroke: colour, "stroke-width": 3, "stroke-linecap": "round" })
    .forEach(([k, v]) => line.setAttribute(k, v));
  if (dashed) line.setAttribute("stroke-dasharray", "6 4");
  svg.append(line);
  return svg;
}

/** A CSS custom property of the document (the colours live in base.css). */
export function cssVar(name) {
  return getComputedStyle(document.documentElement).getPropertyValue(name).trim();
}
