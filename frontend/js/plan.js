// The mission planner (/plan): start, goal and adversary on the map, a context, whose weights;
// keep-out zones both plans go around; the path over the costmap with its metrics (and, when
// asked, how the robot followed it), a second plan beside it for comparison; the costmap, the
// Nav2 bundle and the path to download; IOC fitted to drawn or recorded demonstrations.

import { ApiError, adminToken, api } from "./api.js";
import { $, fmtMetres, fmtNum, fmtPct, groupLabel, h, replace } from "./dom.js";
import { MapView, costmapLegend, mapLegend } from "./mapview.js";
import { Notices } from "./notices.js";
import { PointPicker, attributionLine, loadScenes, sceneOptions } from "./picker.js";
import { densify } from "./records.js";
import {
  closesRing, decodeZones, encodeZones, executionRows, formatVertices, keepoutField, nextZoneName,
  parseVertices, recordingDemonstrations, zoneProblem,
} from "./zones.js";

const notices = new Notices($("#notices"));
notices.watch(api);

/** Mission contexts: how much of each layer goes into the combined cost. */
export const CONTEXTS = {
  traverse: { name: "Traverse fast", concealment: 0 },
  conceal: { name: "Conceal", concealment: 1 },
  balance: { name: "Balance", concealment: 0.5 },
  custom: { name: "Custom", concealment: null },
};
const LAYERS = ["traversability", "concealment"];

const page = {
  scene: null,
  scenes: [],
  sessions: null, // from the admin listing, when this tab holds the admin token
  fits: [], // IOC fits of the scenes shown (stored ones and those made here): {id, scene_id, mode, weights, label}
  plans: [],
  picker: null,
  demo: null, // the demonstration being drawn: {mode, points}
  zones: [], // keep-out zones: {name, polygon}, on both plans and in the URL
  drawing: null, // the zone being drawn: {polygon}
  recording: null, // drives read from a robot's recording: {mode, demonstrations, summary}
};

// ------------------------------------------------------------------ one plan's settings
class PlanSettings {
  constructor(key, title, preset) {
    this.key = key; // "a" | "b"
    this.sources = {};
    const ctxName = `${key}-context`;
    this.contextRadios = Object.entries(CONTEXTS).map(([value, c]) =>
      h("label", {}, h("input", { type: "radio", name: ctxName, value, checked: value === preset.context }), c.name));
    this.slider = h("input", { type: "range", min: 0, max: 100, step: 5, value: 50, id: `${key}-slider`, "aria-label": "Concealment share of the cost" });
    this.sliderText = h("output", { for: `${key}-slider`, class: "small mono" });
    this.sliderRow = h("div", { class: "slider-row" }, h("span", { class: "small" }, "Traverse"), this.slider, h("span", { class: "small" }, "Conceal"), this.sliderText);
    this.layerEls = {};
    const layers = LAYERS.map((layer) => this.layerControl(layer, preset[layer]));
    this.el = h("section", { class: `card plan-card plan-${key}`, "aria-label": title },
      h("div", { class: "card-head" }, h("h2", {}, h("span", { class: `plan-swatch ${key}` }), title)),
      h("fieldset", {}, h("legend", {}, "Context"), h("div", { class: "segmented context" }, this.contextRadios)),
      this.sliderRow,
      layers);
    this.el.querySelectorAll(`input[name=${ctxName}]`).forEach((r) => r.addEventListener("change", () => this.sync()));
    this.slider.addEventListener("input", () => this.sync());
    this.sync();
  }

  layerControl(layer, preset = {}) {
    const id = `${this.key}-${layer}`;
    const source = h("select", { id: `${id}-source`, "aria-label": `${layer} weights from` },
      h("option", { value: "session" }, "a labelling session"),
      h("option", { value: "ioc" }, "an IOC fit"),
      h("option", { value: "typed" }, "typed weights"));
    source.value = preset.source || "typed";
    const session = h("input", { id: `${id}-session`, list: `sessions-${layer}`, placeholder: "session id", value: preset.session || "", "aria-label": `${layer} session` });
    const ioc = h("select", { id: `${id}-ioc`, "aria-label": `${layer} IOC fit` });
    const demoButton = h("button", { type: "button", class: "small", onclick: () => startDemo(layer) }, "Draw a demonstration…");
    const importButton = h("button", { type: "button", class: "small", id: `${id}-import`, onclick: () => startImport(layer) }, "Import a recording…");
    const typed = h("div", { class: "typed-weights", id: `${id}-typed` });
    const parts = {
      session: h("div", { class: "source-part" }, session),
      ioc: h("div", { class: "source-part row" }, ioc, demoButton, importButton),
      typed: h("div", { class: "source-part" }, typed),
    };
    const box = h("div", { class: "layer", dataset: { layer } },
      h("div", { class: "layer-head" }, h("label", { for: `${id}-source` }, `${layer[0].toUpperCase()}${layer.slice(1)} weights from`), source),
      Object.values(parts));
    const syncSource = () => { for (const [k, el] of Object.entries(parts)) el.hidden = k !== source.value; };
    source.addEventListener("change", syncSource);
    syncSource();
    this.layerEls[layer] = { box, source, session, ioc, typed, preset };
    return box;
  }

  /** Typed-weight inputs for the scene's groups (a sensible default per layer). */
  setGroups(groups) {
    for (const layer of LAYERS) {
      const { typed, preset } = this.layerEls[layer];
      const defaults = preset.typed || DEFAULT_TYPED[layer];
      replace(typed, groups.map((g) => h("label", { class: "typed-row" }, h("span", { title: g }, groupLabel(g)),
        h("input", { type: "number", step: 0.1, min: -1, max: 1, value: defaults[g] ?? 0, dataset: { group: g }, "aria-label": `${layer} weight of ${groupLabel(g)}` }))));
    }
    this.setFits();
  }

  setFits() {
    for (const layer of LAYERS) {
      const { ioc } = this.layerEls[layer];
      const fits = page.fits.filter((f) => f.mode === layer && String(f.scene_id) === String(page.scene?.id));
      const keep = ioc.value;
      replace(ioc, fits.length ? fits.map((f) => h("option", { value: f.id }, f.label)) : h("option", { value: "" }, "no fit yet — draw one"));
      if (fits.some((f) => f.id === keep)) ioc.value = keep;
      else if (fits.length) ioc.value = fits[fits.length - 1].id;
    }
  }

  concealmentShare() {
    const ctx = this.el.querySelector(`input[name=${this.key}-context]:checked`).value;
    return CONTEXTS[ctx].concealment ?? Number(this.slider.value) / 100;
  }

  sync() {
    const ctx = this.el.querySelector(`input[name=${this.key}-context]:checked`).value;
    this.sliderRow.hidden = ctx !== "custom";
    const c = this.concealmentShare();
    this.sliderText.textContent = `${Math.round(100 * (1 - c))} / ${Math.round(100 * c)}`;
    this.layerEls.traversability.box.hidden = c >= 1;
    this.layerEls.concealment.box.hidden = c <= 0;
  }

  contextLabel() {
    const ctx = this.el.querySelector(`input[name=${this.key}-context]:checked`).value;
    const c = this.concealmentShare();
    return ctx === "custom" ? `custom ${Math.round(100 * (1 - c))}/${Math.round(100 * c)}` : CONTEXTS[ctx].name.toLowerCase();
  }

  /** The body of POST /api/costmaps for this plan, or a sentence saying what is missing. */
  costmapBody(sceneId, points, inflation) {
    const c = this.concealmentShare();
    const body = { scene_id: sceneId, context: { traversability: round(1 - c), concealment: round(c) }, inflation, keepout: keepoutField(page.zones) };
    if (points.adversary) body.adversary = points.adversary;
    for (const layer of LAYERS) {
      if (body.context[layer] <= 0) continue;
      const { source, session, ioc, typed } = this.layerEls[layer];
      if (source.value === "session") {
        const id = session.value.trim();
        if (!id) throw new Error(`Plan ${this.key.toUpperCase()}: type or pick the labelling session whose ${layer} weights to use.`);
        body[layer] = { session_id: id };
      } else if (source.value === "ioc") {
        if (!ioc.value) throw new Error(`Plan ${this.key.toUpperCase()}: draw or import a demonstration and fit IOC ${layer} weights first.`);
        body[layer] = { ioc_id: ioc.value };
      } else {
        const weights = {};
        typed.querySelectorAll("input").forEach((i) => { weights[i.dataset.group] = Number(i.value) || 0; });
        body[layer] = { weights };
      }
    }
    if (body.context.concealment > 0 && !points.adversary) {
      throw new Error("Place the adversary on the map: concealment needs to know who is looking.");
    }
    return body;
  }
}

const round = (v) => Math.round(v * 1000) / 1000;

// Typed weights a planner would start from: roads and grass good, water and railway
// tracks bad; trees and buildings conceal.
const DEFAULT_TYPED = {
  traversability: { road: 1, grass: 0.6, sand: 0.2, tree_bush: -0.4, rock: -0.5, water: -1, building_sidewalk_wall_fence: 0.3, rail: -0.5 },
  concealment: { tree_bush: 1, building_sidewalk_wall_fence: 0.9, rock: 0.4, water: -0.5, sand: -0.2, grass: -0.3, road: -0.6, rail: -0.6 },
};

// ------------------------------------------------------------------ result maps
class PlanResult {
  constructor(key, title) {
    this.key = key;
    this.mapEl = h("div", { class: "result-map" });
    this.caption = h("p", { class: "muted small result-caption" }, "Place the points and press Plan mission.");
    this.downloads = h("div", { class: "downloads row", hidden: true });
    this.figures = h("p", { class: "figures", hidden: true });
    this.showCostmap = true;
    this.toggle = h("button", { type: "button", class: "ghost small", hidden: true, onclick: () => this.flip() }, "Show terrain");
    this.el = h("section", { class: `card result result-${key}`, "aria-label": title },
      h("div", { class: "card-head" }, h("h2", {}, h("span", { class: `plan-swatch ${key}` }), title), this.toggle),
      this.mapEl, this.figures, this.caption, this.downloads);
    this.map = new MapView(this.mapEl, { label: `${title}: costmap and path`, maxHeight: () => Math.max(260, window.innerHeight - 300) });
    this.costmap = null;
  }

  async setScene(scene) {
    this.scene = scene;
    this.costmap = null;
    this.map.setScene(scene);
    this.downloads.hidden = true;
    this.figures.hidden = true;
    this.toggle.hidden = true;
    this.showCostmap = true;
    this.toggle.textContent = "Show terrain";
    this.caption.textContent = "Place the points and press Plan mission.";
    await this.map.setBase(`/api/scenes/${encodeURIComponent(scene.id)}/map.png`);
  }

  /** The headline figures right under the map. */
  showMetrics(r) {
    const seen = r.unconcealed_fraction === null ? null : fmtPct(r.unconcealed_fraction, 1);
    replace(this.figures,
      h("span", { class: "figure" }, h("b", {}, fmtMetres(r.length_m)), " long"),
      seen ? h("span", { class: "figure" }, h("b", {}, seen), " seen") : null,
      h("span", { class: "figure" }, "cost ", h("b", {}, fmtNum(r.cost, 1))),
      r.execution ? this.followed(r.execution) : null);
    this.figures.hidden = false;
  }

  /** The path-following headline: followed or not, and how often the footprint touched. */
  followed(run) {
    const contacts = run.collisions + run.keepout_entries;
    return h("span", { class: `figure ${contacts ? "bad" : ""}`, title: "Path following: the robot's footprint driven along the path" },
      h("b", {}, run.completed ? "followed" : "not followed"),
      contacts ? `, ${contacts} contact${contacts > 1 ? "s" : ""}` : ", no contact");
  }

  async flip() {
    this.showCostmap = !this.showCostmap;
    this.toggle.textContent = this.showCostmap ? "Show terrain" : "Show costmap";
    await this.drawBase();
  }

  async drawBase() {
    const url = this.costmap && this.showCostmap
      ? `/api/costmaps/${encodeURIComponent(this.costmap.id)}.png`
      : `/api/scenes/${encodeURIComponent(this.scene.id)}/map.png`;
    await this.map.setBase(url);
  }

  async show(costmap, caption) {
    this.costmap = costmap;
    const base = `/api/costmaps/${encodeURIComponent(costmap.id)}`;
    await this.drawBase();
    this.toggle.hidden = false;
    this.caption.textContent = caption;
    replace(this.downloads,
      h("span", { class: "small muted" }, "Costmap:"),
      h("a", { class: "button small", href: `${base}.png`, download: `costmap-${costmap.id}.png` }, "PNG"),
      h("a", { class: "button small", href: `${base}.npy`, download: `costmap-${costmap.id}.npy` }, "NPY"),
      h("a", { class: "button small", href: `${base}/ros.zip`, download: `costmap-${costmap.id}-ros.zip` }, "ROS zip"),
      h("a", { class: "button small", href: costmap.nav2_zip, download: `costmap-${costmap.id}-nav2.zip`, title: "Keep-out mask and parameters for Nav2's KeepoutFilter" }, "Nav2 bundle"));
    this.downloads.hidden = false;
  }

  /** The planned path's downloads (GeoJSON, CSV, a ROS 2 MCAP bag of a nav_msgs/Path). */
  showPath(result) {
    const base = `/api/missions/${encodeURIComponent(result.mission_id)}/path`;
    this.downloads.append(h("span", { class: "downloads-path row" },
      h("span", { class: "small muted" }, "Path:"),
      ["geojson", "csv", "mcap"].map((fmt) => h("a", { class: "button small", href: `${base}.${fmt}`, download: `mission-${result.mission_id}.${fmt}` }, fmt === "geojson" ? "GeoJSON" : fmt.toUpperCase()))));
  }
}

// ------------------------------------------------------------------ map clicks
/** Let clicks on the result maps do `onPick` (drawing), or, with null, place points again. */
function captureClicks(onPick) {
  for (const p of page.plans) {
    p.result.map.onPick = onPick || ((point) => page.picker.pick(point));
  }
}

// ------------------------------------------------------------------ keep-out zones
function drawZones() {
  for (const p of page.plans) {
    if (p.active) p.result.map.setZones(page.zones, page.drawing ? page.drawing.polygon : null);
  }
}

/** The zones changed: list them, draw them, keep them in the URL. */
function zonesChanged() {
  replace($("#zone-list"), page.zones.length
    ? page.zones.map((z, i) => h("li", { class: "zone-row", dataset: { zone: String(i) } },
      h("span", { class: "zone-swatch", "aria-hidden": "true" }),
      h("input", { value: z.name, maxlength: 200, "aria-label": `Name of keep-out zone ${i + 1}`,
        onchange: (e) => { z.name = e.target.value.trim() || nextZoneName(page.zones.filter((o) => o !== z)); e.target.value = z.name; zonesChanged(); } }),
      h("span", { class: "small muted" }, `${z.polygon.length} vertices`),
      h("button", { type: "button", class: "small danger", "aria-label": `Delete keep-out zone ${z.name}`, onclick: () => deleteZone(i) }, "Delete")))
    : h("li", { class: "muted small" }, "None yet."));
  drawZones();
  syncUrl();
}

function deleteZone(i) {
  const [gone] = page.zones.splice(i, 1);
  notices.show("zones", "ok", `Keep-out zone '${gone.name}' deleted; plan again to see the paths without it.`, { timeoutMs: 5000 });
  zonesChanged();
  $("#zone-draw").focus();
}

function startZone() {
  if (page.demo) endDemo();
  endImport();
  page.drawing = { polygon: [] };
  $("#zone-name").value = nextZoneName(page.zones);
  $("#zone-bar").hidden = false;
  zoneBarText();
  captureClicks((point) => {
    const map = page.plans[0].result.map;
    // A click within a few pixels of the first vertex closes the outline.
    if (closesRing(page.drawing.polygon, point, 8 * map.metresPerPixel())) closeZone();
    else {
      page.drawing.polygon.push(point);
      zoneBarText();
      drawZones();
    }
  });
  drawZones();
  $("#zone-name").focus();
}

function zoneBarText() {
  const n = page.drawing.polygon.length;
  $("#zone-text").textContent = n < 3
    ? `Click the map to place the zone's vertices (${n} so far, at least 3); Esc cancels. By keyboard: "Type a zone's vertices".`
    : `${n} vertices: click the first one (or Close zone) to finish, or place more.`;
  $("#zone-close").disabled = n < 3;
  $("#zone-undo").disabled = n === 0;
}

function addZone(name, polygon) {
  const problem = zoneProblem(polygon);
  if (problem) {
    notices.error(`Keep-out zone '${name}': ${problem}`, "zone-error");
    return false;
  }
  notices.clear("zone-error");
  page.zones.push({ name: name || nextZoneName(page.zones), polygon });
  zonesChanged();
  return true;
}

function closeZone() {
  if (!page.drawing) return;
  const name = $("#zone-name").value.trim() || nextZoneName(page.zones);
  if (addZone(name, page.drawing.polygon)) {
    notices.show("zones", "ok", `Keep-out zone '${name}' added; plan again to go around it.`, { timeoutMs: 5000 });
    endZone();
  }
}

function endZone() {
  if (!page.drawing) return;
  page.drawing = null;
  $("#zone-bar").hidden = true;
  captureClicks(null);
  drawZones();
  $("#zone-draw").focus();
}

function addTypedZone() {
  let polygon;
  try {
    polygon = parseVertices($("#zone-typed-vertices").value);
  } catch (err) {
    notices.error(err.message, "zone-error");
    return;
  }
  const name = $("#zone-typed-name").value.trim() || nextZoneName(page.zones);
  if (addZone(name, polygon)) {
    $("#zone-typed-vertices").value = "";
    $("#zone-typed-name").value = "";
    notices.show("zones", "ok", `Keep-out zone '${name}' added; plan again to go around it.`, { timeoutMs: 5000 });
  }
}

/** The zones, the scene and the points in the address, so that a link reproduces the plan. */
function syncUrl() {
  const params = new URLSearchParams(location.search);
  const zones = encodeZones(page.zones);
  if (zones) params.set("keepout", zones);
  else params.delete("keepout");
  if (page.scene) params.set("scene", page.scene.id);
  const pts = page.picker ? page.picker.get() : {};
  for (const name of ["start", "goal", "adversary"]) {
    if (pts[name]) params.set(name, pts[name].join(","));
  }
  const query = params.toString();
  history.replaceState(null, "", `${location.pathname}${query ? `?${query}` : ""}${location.hash}`);
}

/** The [x, y] of a point parameter ("x,y") of the address, or null. */
function urlPoint(params, name) {
  const parts = (params.get(name) || "").split(",").map(Number);
  return parts.length === 2 && parts.every(Number.isFinite) ? parts : null;
}

// ------------------------------------------------------------------ demonstrations (IOC)
/** A new IOC fit: offered to both plans' layer of its mode, and chosen there. */
function registerFit(fit, mode, what) {
  const n = page.fits.filter((f) => f.mode === mode && String(f.scene_id) === String(page.scene.id)).length + 1;
  const label = `IOC ${mode} fit ${n} (${what})`;
  page.fits.push({ id: fit.id, scene_id: page.scene.id, mode, weights: fit.weights, label });
  for (const p of page.plans) {
    p.settings.setFits();
    p.settings.layerEls[mode].ioc.value = fit.id; // the new fit, even where another was chosen
    p.settings.layerEls[mode].source.value = "ioc";
    p.settings.layerEls[mode].source.dispatchEvent(new Event("change"));
  }
  notices.show("ioc", "ok", `${label}: fitted in ${fit.iterations} iterations.`, { timeoutMs: 5000 });
}

async function fitIoc(mode, demonstrations) {
  const body = { scene_id: page.scene.id, mode, demonstrations };
  const pts = page.picker.get();
  if (pts.adversary) body.adversary = pts.adversary;
  return api.post("/api/ioc", body);
}

function startDemo(mode) {
  const pts = page.picker.get();
  if (!pts.start || !pts.goal) {
    notices.error("Place the start and goal first; a demonstration drives from one to the other.");
    return;
  }
  endZone();
  endImport();
  page.demo = { mode, points: [pts.start] };
  const bar = $("#demo-bar");
  bar.hidden = false;
  $("#demo-text").textContent = `Demonstration for ${mode}: click waypoints on map A from the start towards the goal, then Fit. The goal is added at the end.`;
  drawPaths();
  captureClicks((p) => {
    page.demo.points.push(p);
    drawPaths();
  });
  page.plans[0].result.el.scrollIntoView({ block: "nearest" });
}

function endDemo() {
  page.demo = null;
  $("#demo-bar").hidden = true;
  captureClicks(null);
  drawPaths();
}

async function fitDemo() {
  const demo = page.demo;
  const pts = page.picker.get();
  const path = densify([...demo.points, pts.goal], page.scene.resolution);
  $("#demo-fit").disabled = true;
  try {
    const fit = await fitIoc(demo.mode, [path]);
    registerFit(fit, demo.mode, `${demo.points.length - 1} waypoints`);
    endDemo();
  } catch (err) {
    notices.error(err.message);
  } finally {
    $("#demo-fit").disabled = false;
  }
}

// A robot's recording (a ROS bag, CSV or GeoJSON) read by the server onto the scene's grid,
// its drives shown on the map, then fitted as IOC demonstrations.
function startImport(mode) {
  if (page.demo) endDemo();
  endZone();
  page.recording = null;
  $("#import-bar").dataset.mode = mode;
  $("#import-text").textContent = `Demonstrations for ${mode} from a robot's recording: a ROS 1 .bag, a ROS 2 .db3 / .mcap (or a .zip of the bag folder), a .csv with x,y columns or a .geojson of lines, in the map frame.`;
  $("#import-summary").textContent = "";
  $("#import-fit").disabled = true;
  $("#import-bar").hidden = false;
  drawPaths();
  $("#import-file").focus();
}

function endImport() {
  if ($("#import-bar").hidden) return;
  page.recording = null;
  $("#import-bar").hidden = true;
  drawPaths();
}

async function readRecording() {
  const file = $("#import-file").files[0];
  if (!file) {
    notices.error("Choose the recording to read first.", "import-error");
    return;
  }
  const form = new FormData();
  form.append("file", file);
  const topic = $("#import-topic").value.trim();
  if (topic) form.append("topic", topic);
  if ($("#import-cut").checked) form.append("drive_seconds", "30");
  $("#import-read").disabled = true;
  replace($("#import-summary"), h("span", { class: "spinner" }), " Reading…");
  try {
    const recording = await api.post(`/api/scenes/${encodeURIComponent(page.scene.id)}/trajectories`, form);
    const read = recordingDemonstrations(recording);
    page.recording = { mode: $("#import-bar").dataset.mode, ...read };
    $("#import-summary").textContent = `${read.summary}. Shown dotted on the map.`;
    $("#import-fit").disabled = false;
    notices.clear("import-error");
    drawPaths();
    page.plans[0].result.map.fitTo(read.demonstrations.flat());
  } catch (err) {
    $("#import-summary").textContent = "";
    notices.error(err.message, "import-error");
  } finally {
    $("#import-read").disabled = false;
  }
}

async function fitRecording() {
  const rec = page.recording;
  if (!rec) return;
  $("#import-fit").disabled = true;
  try {
    const fit = await fitIoc(rec.mode, rec.demonstrations);
    registerFit(fit, rec.mode, rec.summary.split(":")[0]);
    endImport();
    page.plans[0].result.map.fitTo(null);
  } catch (err) {
    notices.error(err.message, "import-error");
    $("#import-fit").disabled = false;
  }
}

// ------------------------------------------------------------------ planning
function inflation() {
  return {
    inscribed_radius: Number($("#inscribed").value),
    inflation_radius: Number($("#inflation").value),
    cost_scaling_factor: Number($("#scaling").value),
  };
}

function drawPaths() {
  const trajectories = page.plans.filter((p) => p.path).map((p) => ({ points: p.path.path, kind: p.key, label: p.key.toUpperCase() }));
  if (page.demo) trajectories.push({ points: page.demo.points, kind: "demo", label: "demo" });
  if (page.recording) trajectories.push(...page.recording.demonstrations.map((points) => ({ points, kind: "demo" })));
  for (const p of page.plans) {
    if (!p.active) continue;
    p.result.map.setTrajectories(trajectories);
  }
}

async function planOne(p, points) {
  const body = p.settings.costmapBody(page.scene.id, points, inflation());
  const costmap = await api.post("/api/costmaps", body);
  const simulate = $("#simulate").checked;
  const result = await api.post("/api/plan", { scene_id: page.scene.id, start: points.start, goal: points.goal, costmap_id: costmap.id, simulate });
  p.path = result;
  p.body = body;
  const zones = costmap.keepout.length ? ` · ${costmap.keepout.length} keep-out zone${costmap.keepout.length > 1 ? "s" : ""}` : "";
  await p.result.show(costmap, `${p.settings.contextLabel()} · ${describeSources(body)}${zones}`);
  p.result.showPath(result);
  p.result.showMetrics(result);
  return result;
}

function describeSources(body) {
  return LAYERS.filter((l) => body[l]).map((l) => {
    const src = body[l];
    const known = src.session_id && (page.sessions || []).find((s) => String(s.id) === String(src.session_id));
    const what = known ? `${known.annotator}'s session` : src.session_id ? `session ${src.session_id}` : src.ioc_id ? "IOC fit" : "typed weights";
    return `${l}: ${what}`;
  }).join(" · ");
}

async function planAll(event) {
  event?.preventDefault();
  notices.clear("error");
  const points = page.picker.get();
  if (!points.start || !points.goal) {
    notices.error("Place both the start and the goal on the map.");
    return;
  }
  const button = $("#plan-button");
  button.disabled = true;
  replace($("#plan-status"), h("span", { class: "spinner" }), " Planning…");
  const active = page.plans.filter((p) => p.active);
  for (const p of active) p.path = null;
  const outcomes = await Promise.allSettled(active.map((p) => planOne(p, points)));
  outcomes.forEach((o, i) => {
    if (o.status === "rejected") {
      const p = active[i];
      p.result.caption.textContent = `No path: ${o.reason.message}`;
      p.result.figures.hidden = true;
      notices.error(`Plan ${p.key.toUpperCase()}: ${o.reason.message}`, `error-${p.key}`);
    } else notices.clear(`error-${active[i].key}`);
  });
  drawPaths();
  showMetrics();
  button.disabled = false;
  $("#plan-status").textContent = "";
  document.body.dataset.planned = String(Date.now());
}

function showMetrics() {
  const planned = page.plans.filter((p) => p.active && p.path);
  $("#metrics-card").hidden = !planned.length;
  if (!planned.length) return;
  const rows = [
    ["Length", (r) => fmtMetres(r.length_m), (r) => r.length_m],
    ["Unconcealed", (r) => (r.unconcealed_fraction === null ? "no adversary" : fmtPct(r.unconcealed_fraction, 1)), (r) => r.unconcealed_fraction],
    ["Cost", (r) => fmtNum(r.cost, 1), (r) => r.cost],
    ["Failure", (r) => r.failure || "none", null],
    ["Planning time", (r) => `${fmtNum(r.planning_ms, 0)} ms`, null],
  ];
  const two = planned.length === 2;
  const checked = planned.filter((p) => p.path.execution);
  const following = checked.length ? executionRows(checked[0].path.execution).map(([key, name], k) => [name, key, (r) => (r.execution ? executionRows(r.execution)[k][2] : "not checked")]) : [];
  replace($("#metrics"),
    h("thead", {}, h("tr", {}, h("th", {}, ""), planned.map((p) => h("th", { class: "num" }, h("span", { class: `plan-swatch ${p.key}` }), `Plan ${p.key.toUpperCase()}`)), two ? h("th", { class: "num" }, "B − A") : null)),
    h("tbody", {}, rows.map(([name, fmt, num]) => {
      let diff = null;
      if (two && num) {
        const [va, vb] = planned.map((p) => num(p.path));
        if (va !== null && va !== undefined && vb !== null && vb !== undefined) {
          const d = vb - va;
          const sign = d >= 0 ? "+" : "−";
          const size = Math.abs(d);
          diff = name === "Unconcealed" ? `${sign}${(100 * size).toFixed(1)} pts` : name === "Length" ? `${sign}${fmtMetres(size)}` : `${sign}${size.toFixed(1)}`;
        }
      }
      return h("tr", { dataset: { metric: name.toLowerCase().replace(/ /g, "-") } }, h("th", { scope: "row" }, name), planned.map((p) => h("td", { class: "num" }, fmt(p.path))), two ? h("td", { class: "num muted" }, diff ?? "") : null);
    }),
    following.map(([name, key, text]) => h("tr", { class: "execution", dataset: { metric: key } }, h("th", { scope: "row" }, name),
      planned.map((p) => h("td", { class: "num" }, text(p.path))), two ? h("td", {}, "") : null))));
}

// ------------------------------------------------------------------ scene and sessions
async function loadSessions() {
  if (!adminToken.get()) return;
  try {
    page.sessions = await api.get("/api/sessions", { admin: true });
  } catch (err) {
    if (!(err instanceof ApiError && err.status === 401)) notices.show("sessions", "warn", `Sessions could not be listed: ${err.message}`, { timeoutMs: 6000 });
  }
}

function sessionLists() {
  for (const layer of LAYERS) {
    const list = $(`#sessions-${layer}`);
    const own = (page.sessions || []).filter((s) => s.mode === layer && String(s.scene_id) === String(page.scene.id));
    replace(list, own.map((s) => h("option", { value: s.id }, `${s.annotator} · ${s.n_answers} answers`)));
  }
}

/** The IOC fits stored for a scene (GET /api/ioc), oldest first, so the newest is preselected. */
async function loadFits(sceneId) {
  try {
    const stored = await api.get(`/api/ioc?scene_id=${encodeURIComponent(sceneId)}`);
    const known = new Set(page.fits.map((f) => String(f.id)));
    for (const f of [...stored].reverse()) {
      if (known.has(String(f.id))) continue;
      const when = f.created_at ? new Date(f.created_at).toLocaleString() : `${f.iterations} iterations`;
      page.fits.push({ id: f.id, scene_id: f.scene_id, mode: f.mode, weights: f.weights, label: `IOC ${f.mode} fit of ${when}` });
    }
  } catch (err) {
    // The page's own fits are still offered.
    notices.show("fits", "warn", `IOC fits could not be listed: ${err.message}`, { timeoutMs: 6000 });
  }
}

async function setScene(summary) {
  page.scene = summary;
  await loadFits(summary.id);
  replace($("#attribution"), attributionLine(summary));
  for (const p of page.plans) {
    p.path = null;
    p.settings.setGroups(Object.keys(summary.groups));
  }
  sessionLists();
  await Promise.all([page.picker.setScene(summary, { keep: true }), ...page.plans.filter((p) => p.active).map((p) => p.result.setScene(summary))]);
  page.picker.render();
  $("#metrics-card").hidden = true;
  drawPaths();
  drawZones();
  syncUrl();
}

function setCompare(on) {
  const b = page.plans[1];
  b.active = on;
  b.settings.el.hidden = !on;
  b.result.el.hidden = !on;
  $("#compare-toggle").setAttribute("aria-pressed", String(on));
  $("#compare-toggle").textContent = on ? "Remove the second plan" : "Add a second plan";
  $("#result-maps").classList.toggle("two", on);
  if (on && page.scene) {
    b.result.setScene(page.scene).then(() => { b.result.map.setMarkers(page.picker.get()); drawPaths(); drawZones(); });
  }
  if (!on) b.path = null;
  showMetrics();
  drawPaths();
}

async function init() {
  const params = new URLSearchParams(location.search);
  const presetA = { context: params.get("concealment") && !params.get("traversability") ? "conceal" : "traverse" };
  const presetB = { context: "conceal" };
  for (const layer of LAYERS) {
    const sid = params.get(layer);
    presetA[layer] = sid ? { source: "session", session: sid } : { source: "typed" };
    presetB[layer] = { source: sid ? "session" : "typed", session: sid || "" };
  }
  if (params.get("traversability") && params.get("concealment")) presetA.context = "balance";

  $("#plan-form").prepend(...LAYERS.map((l) => h("datalist", { id: `sessions-${l}` })));
  const plansEl = $("#plans");
  page.plans = [["a", "Plan A", presetA], ["b", "Plan B", presetB]].map(([key, title, preset]) => {
    const settings = new PlanSettings(key, title, preset);
    const result = new PlanResult(key, title);
    plansEl.append(settings.el);
    $("#result-maps").append(result.el);
    return { key, settings, result, active: key === "a", path: null };
  });
  page.picker = new PointPicker($("#points"), { withMap: false, idPrefix: "plan", onChange: () => syncUrl() });
  for (const p of page.plans) page.picker.attach(p.result.map);
  // Points of a link are placed as they are (the page suggests others only for a bare link).
  const linkedPoints = {};
  for (const name of ["start", "goal", "adversary"]) {
    const point = urlPoint(params, name);
    if (point) page.picker.values[name] = linkedPoints[name] = point;
  }
  const linked = decodeZones(params.get("keepout"));
  page.zones = linked.zones;
  if (linked.error) notices.show("zones", "warn", linked.error);
  const legend = h("div", { class: "result-legends" },
    mapLegend(["a", "b", "start", "goal", "adversary", "keepout"], { a: "Plan A path", b: "Plan B path" }), costmapLegend());
  $("#result-maps").after(legend);
  const demoBar = h("div", { class: "notice info", id: "demo-bar", hidden: true },
    h("div", { class: "notice-text", id: "demo-text" }),
    h("button", { type: "button", id: "demo-undo", onclick: () => { if (page.demo.points.length > 1) page.demo.points.pop(); drawPaths(); } }, "Remove last"),
    h("button", { type: "button", class: "primary", id: "demo-fit", onclick: fitDemo }, "Fit"),
    h("button", { type: "button", onclick: endDemo }, "Cancel"));
  $("#result-maps").before(demoBar);
  const zoneBar = h("div", { class: "notice info", id: "zone-bar", hidden: true, role: "group", "aria-label": "Drawing a keep-out zone" },
    h("div", { class: "notice-text", id: "zone-text", role: "status" }),
    h("label", { class: "zone-name" }, "Name ", h("input", { id: "zone-name", maxlength: 200,
      onkeydown: (e) => { if (e.key === "Enter") { e.preventDefault(); closeZone(); } } })),
    h("button", { type: "button", id: "zone-undo", onclick: () => { page.drawing.polygon.pop(); zoneBarText(); drawZones(); } }, "Remove last"),
    h("button", { type: "button", class: "primary", id: "zone-close", onclick: closeZone }, "Close zone"),
    h("button", { type: "button", id: "zone-cancel", onclick: endZone }, "Cancel"));
  $("#result-maps").before(zoneBar);
  const importBar = h("div", { class: "notice info", id: "import-bar", hidden: true, role: "group", "aria-label": "Importing a recording" },
    h("div", { class: "import-grid" },
      h("p", { class: "notice-text", id: "import-text" }),
      h("div", { class: "row" },
        h("label", { for: "import-file", class: "sr-only" }, "Recording file"),
        h("input", { type: "file", id: "import-file", accept: ".bag,.db3,.mcap,.zip,.csv,.txt,.geojson,.json" }),
        h("input", { id: "import-topic", placeholder: "topic, if several", "aria-label": "Topic to read (only needed when the bag has several pose topics)" }),
        h("label", { class: "check" }, h("input", { type: "checkbox", id: "import-cut", checked: true }), "30-s drives")),
      h("div", { class: "row" },
        h("button", { type: "button", id: "import-read", onclick: readRecording }, "Read"),
        h("button", { type: "button", class: "primary", id: "import-fit", disabled: true, onclick: fitRecording }, "Fit IOC"),
        h("button", { type: "button", onclick: endImport }, "Cancel"),
        h("span", { class: "small", id: "import-summary", role: "status" }))));
  $("#result-maps").before(importBar);
  setCompare(false);

  $("#plan-form").addEventListener("submit", planAll);
  $("#compare-toggle").addEventListener("click", () => setCompare(!page.plans[1].active));
  $("#zone-draw").addEventListener("click", startZone);
  $("#zone-typed-add").addEventListener("click", addTypedZone);
  document.addEventListener("keydown", (e) => {
    if (e.key !== "Escape") return;
    if (page.drawing) endZone();
    else if (page.demo) endDemo();
    else if (!$("#import-bar").hidden) endImport();
  });
  zonesChanged();

  try {
    [page.scenes] = await Promise.all([loadScenes(), loadSessions()]);
  } catch (err) {
    notices.error(err.message);
    return;
  }
  if (!page.scenes.length) {
    notices.error("The server has no scene yet; add one first.");
    return;
  }
  const sel = $("#scene");
  sceneOptions(sel, page.scenes, params.get("scene") || page.scenes[0].id);
  sel.addEventListener("change", () => setScene(page.scenes.find((s) => String(s.id) === sel.value)));
  await setScene(page.scenes.find((s) => String(s.id) === sel.value) || page.scenes[0]);
  await page.picker.ready;
  // A link giving some points only: the suggestion moved the others; the link's stay.
  for (const [name, point] of Object.entries(linkedPoints)) {
    const now = page.picker.values[name];
    if (!now || now[0] !== point[0] || now[1] !== point[1]) page.picker.set(name, point);
  }
  document.body.dataset.ready = "true";
}

init();
