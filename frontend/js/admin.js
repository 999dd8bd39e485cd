// The admin dashboard (/admin): sessions at a glance, one session in depth, sessions compared.
//
// Routes live in the hash: "#/" the sessions table, "#/session/<id>" one session,
// "#/compare/<id>,<id>,..." several annotators side by side, "#/new" a labelling link.

import { ApiError, adminToken, api } from "./api.js";
import { SERIES_COLOURS, barChart, lineChart, weightsChart } from "./chart.js";
import { $, fmtAgo, fmtPct, fmtSeconds, groupLabel, h, lineSwatch, median, replace, saveBlob, toMillis } from "./dom.js";
import { MapView, costmapLegend, loadImage } from "./mapview.js";
import { Notices } from "./notices.js";
import { PointPicker, attributionLine, sceneOptions } from "./picker.js";
import { agreement, annotatorModelRows, answersCsv, medianSeconds, readExport, sessionRow } from "./records.js";

const notices = new Notices($("#notices"));
notices.watch(api);
const view = $("#view");

const cache = { scenes: null, sessions: null };

// ------------------------------------------------------------------ token gate
function gate(message) {
  view.hidden = true;
  $("#gate").hidden = false;
  if (message) notices.error(message);
  $("#token").focus();
}

$("#gate-form").addEventListener("submit", (event) => {
  event.preventDefault();
  const value = $("#token").value.trim();
  if (!value) return;
  adminToken.set(value);
  $("#token").value = "";
  notices.clear("error");
  route();
});

/** Run an admin call; a refused token sends the admin back to the sign-in. */
async function admin(fn) {
  try {
    return await fn();
  } catch (err) {
    if (err instanceof ApiError && err.status === 401) {
      adminToken.clear();
      gate(err.message);
      throw err;
    }
    throw err;
  }
}

async function scenesById() {
  if (!cache.scenes) cache.scenes = await api.get("/api/scenes");
  return Object.fromEntries(cache.scenes.map((s) => [s.id, s]));
}

// ------------------------------------------------------------------ the sessions table
const listState = { sort: "last", dir: -1, filter: "", mode: "", selected: new Set() };

const COLUMNS = [
  { key: "annotator", label: "Annotator" },
  { key: "scene", label: "Scene" },
  { key: "mode", label: "Mode" },
  { key: "answers", label: "Answers", num: true },
  { key: "convergence", label: "Convergence" },
  { key: "last", label: "Last activity" },
  { key: "median", label: "Median response", num: true },
  { key: "learner", label: "Learner" },
];

async function listView() {
  const [sessions, scenes] = await Promise.all([admin(() => api.get("/api/sessions", { admin: true })), scenesById()]);
  cache.sessions = sessions;
  const rows = sessions.map((s) => sessionRow(s, scenes));
  const filterInput = h("input", { type: "search", id: "filter", placeholder: "Annotator or scene", value: listState.filter, "aria-label": "Filter sessions by annotator or scene" });
  const modeSelect = h("select", { id: "mode-filter", "aria-label": "Filter by mode" },
    h("option", { value: "" }, "All modes"), h("option", { value: "traversability" }, "Traversability"), h("option", { value: "concealment" }, "Concealment"));
  modeSelect.value = listState.mode;
  const compare = h("button", { type: "button", id: "compare-button", disabled: listState.selected.size < 2, onclick: () => { location.hash = `#/compare/${[...listState.selected].join(",")}`; } });
  const tbody = h("tbody");
  const thead = h("thead");
  const count = h("span", { class: "muted small", role: "status" });
  const table = h("table", { id: "sessions-table" }, h("caption", { class: "sr-only" }, "Labelling sessions; column headers sort"), thead, tbody);

  const syncCompare = () => {
    compare.disabled = listState.selected.size < 2;
    compare.textContent = `Compare selected (${listState.selected.size})`;
  };
  const visible = () => {
    const q = listState.filter.toLowerCase();
    return rows
      .filter((r) => (!listState.mode || r.mode === listState.mode) && (!q || `${r.annotator} ${r.scene}`.toLowerCase().includes(q)))
      .sort((a, b) => compareRows(a, b, listState.sort) * listState.dir);
  };
  const draw = () => {
    drawHead();
    drawBody();
  };
  const drawHead = () => replace(thead, h("tr", {}, h("th", {}, h("span", { class: "sr-only" }, "Select")), COLUMNS.map((c) =>
      h("th", { class: c.num ? "num" : "", dataset: { col: c.key }, "aria-sort": listState.sort === c.key ? (listState.dir > 0 ? "ascending" : "descending") : "none" },
        h("button", { class: "sort", type: "button", onclick: () => {
          if (listState.sort === c.key) listState.dir = -listState.dir;
          else { listState.sort = c.key; listState.dir = ["annotator", "scene", "mode", "learner"].includes(c.key) ? 1 : -1; }
          draw();
          thead.querySelector(`[data-col="${c.key}"] button`).focus();
        } }, c.label)))));
  const drawBody = () => {
    const shown = visible();
    replace(tbody, shown.length ? shown.map((r) => {
      const box = h("input", { type: "checkbox", "aria-label": `Select ${r.annotator}'s session for comparison`, checked: listState.selected.has(String(r.id)),
        onclick: (e) => e.stopPropagation(),
        onchange: (e) => { if (e.target.checked) listState.selected.add(String(r.id)); else listState.selected.delete(String(r.id)); syncCompare(); } });
      return h("tr", { class: "clickable", dataset: { id: r.id }, onclick: () => { location.hash = `#/session/${r.id}`; } },
        h("td", { class: "select" }, box),
        h("td", {}, h("a", { href: `#/session/${encodeURIComponent(r.id)}`, onclick: (e) => e.stopPropagation() }, r.annotator)),
        h("td", {}, r.scene),
        h("td", {}, h("span", { class: `mode-tag ${r.mode}` }, r.mode)),
        h("td", { class: "num" }, String(r.answers)),
        h("td", {}, r.convergence === null ? "—" : h("div", { class: "conv" }, h("div", { class: "meter" }, h("span", { style: { width: `${Math.round(100 * r.convergence)}%` } })), h("span", { class: "mono small" }, fmtPct(r.convergence)))),
        h("td", { class: "nowrap", title: r.last ? new Date(r.last).toLocaleString() : "" }, fmtAgo(r.last)),
        h("td", { class: "num" }, fmtSeconds(r.median)),
        h("td", { class: "small nowrap" }, r.learner));
    }) : h("tr", {}, h("td", { colspan: COLUMNS.length + 1, class: "empty" }, rows.length ? "No session matches the filter." : "No labelling session yet. Create a labelling link, or send annotators to /label.")));
    count.textContent = `${shown.length} of ${rows.length} session${rows.length === 1 ? "" : "s"}`;
  };
  filterInput.addEventListener("input", () => { listState.filter = filterInput.value; draw(); });
  modeSelect.addEventListener("change", () => { listState.mode = modeSelect.value; draw(); });
  const strip = h("div", { class: "stats" });
  const drawStrip = () => {
    const conv = rows.map((r) => r.convergence).filter((c) => c !== null);
    replace(strip,
      stat("Sessions", String(rows.length)),
      stat("Annotators", String(new Set(rows.map((r) => r.annotator)).size)),
      stat("Answers", String(rows.reduce((n, r) => n + r.answers, 0))),
      stat("Median convergence", conv.length ? fmtPct(median(conv)) : "—"),
      stat("Median response", fmtSeconds(median(rows.map((r) => r.median)))));
  };
  drawStrip();
  replace(view,
    h("div", { class: "page-head" }, h("div", { class: "grow" }, h("h1", {}, "Labelling sessions"), count),
      h("a", { class: "button", href: "#/new" }, "New labelling link"),
      h("button", { type: "button", class: "ghost", onclick: () => { adminToken.clear(); gate(); } }, "Sign out")),
    strip,
    h("div", { class: "toolbar row" }, filterInput, modeSelect, h("span", { class: "grow" }), compare),
    h("div", { class: "table-wrap" }, table));
  syncCompare();
  draw();
  document.body.dataset.listed = "true";
}

function compareRows(a, b, key) {
  const va = a[key];
  const vb = b[key];
  if (va === vb) return 0;
  if (va === null || va === undefined) return 1;
  if (vb === null || vb === undefined) return -1;
  return typeof va === "string" ? va.localeCompare(vb) : va - vb;
}

// ------------------------------------------------------------------ one session
async function sessionView(id) {
  const sid = encodeURIComponent(id);
  const [ex, weights, scenes] = await Promise.all([
    admin(() => api.get(`/api/sessions/${sid}/export`, { admin: true })),
    api.get(`/api/sessions/${sid}/weights`).catch(() => null),
    scenesById(),
  ]);
  const rec = readExport(ex);
  const s = rec.session;
  const scene = scenes[s.scene_id];
  // The weights now; the export's own if the weights could not be read a second time.
  const finalW = weights || rec.weights;
  const feats = finalW.features;

  const convChart = h("div", { id: "convergence-chart" });
  const convLine = h("div", { id: "convergence-line" });
  const finalChart = h("div", { id: "final-weights" });
  const previews = h("div", { class: "previews", id: "previews" }, h("p", { class: "muted" }, h("span", { class: "spinner" }), " Building costmaps…"));
  const answersBody = h("tbody");

  replace(view,
    h("p", {}, h("a", { href: "#/" }, "← All sessions")),
    h("div", { class: "page-head" },
      h("div", { class: "grow" }, h("h1", {}, `${s.annotator} · ${s.mode}`),
        h("p", { class: "muted small" }, [
          `${scene ? scene.name : `Scene ${s.scene_id}`} · session ${id}`,
          ` · start [${s.start.join(", ")}] → goal [${s.goal.join(", ")}]`,
          s.adversary ? ` · adversary [${s.adversary.join(", ")}]` : "",
        ].join(""))),
      h("div", { class: "row actions" },
        h("button", { type: "button", id: "export-json", onclick: () => saveBlob(new Blob([JSON.stringify(ex, null, 2)], { type: "application/json" }), `session-${id}.json`) }, "Export JSON"),
        h("button", { type: "button", id: "export-csv", onclick: () => saveBlob(new Blob([answersCsv(rec)], { type: "text/csv" }), `session-${id}-answers.csv`) }, "Answers CSV"),
        h("a", { class: "button", href: `/plan?scene=${encodeURIComponent(s.scene_id)}&${s.mode}=${sid}` }, "Plan with it"),
        h("button", { type: "button", class: "danger", id: "delete-button", onclick: () => deleteSession(s) }, "Delete"))),
    h("div", { class: "stats" },
      stat("Answers", String(rec.answers.length)),
      stat("Convergence", fmtPct(finalW.convergence)),
      stat("Median response", fmtSeconds(medianSeconds(rec))),
      stat("Last activity", fmtAgo(rec.answers.length ? rec.answers[rec.answers.length - 1].answered : toMillis(s.created_at))),
      stat("Status", s.status)),
    h("div", { class: "session-grid" },
      h("section", { class: "card area-conv", "aria-labelledby": "conv-title" },
        h("div", { class: "card-head" }, h("h2", { id: "conv-title" }, "Weights after each answer"), h("span", { class: "muted small" }, "one line per terrain group")),
        convChart,
        h("h3", { class: "sub" }, "Convergence"), convLine),
      h("section", { class: "card area-final", "aria-labelledby": "final-title" },
        h("div", { class: "card-head" }, h("h2", { id: "final-title" }, "Final weights"), h("span", { class: "muted small" }, "mean ± spread")),
        finalChart,
        annotatorModel(weights)),
      h("section", { class: "card area-previews", "aria-labelledby": "prev-title" },
        h("div", { class: "card-head" }, h("h2", { id: "prev-title" }, "Costmap previews")), previews, costmapLegend(), attributionLine(scene)),
      h("section", { class: "card area-answers", "aria-labelledby": "ans-title" },
        h("div", { class: "card-head" }, h("h2", { id: "ans-title" }, "Answers in order"), h("span", { class: "muted small" }, "A = blue solid, B = pink dashed")),
        h("div", { class: "table-wrap answers-wrap" }, h("table", { id: "answers-table" },
          h("thead", {}, h("tr", {}, h("th", { class: "num" }, "#"), h("th", {}, "Pair"), h("th", {}, "Choice"), h("th", { class: "num" }, "Time taken"))),
          answersBody)))));

  const hist = rec.history;
  if (hist.length) {
    lineChart(convChart, {
      x: hist.map((w) => w.n),
      series: feats.map((f) => ({ name: groupLabel(f), values: hist.map((w) => w.mean[f]) })),
      domain: [-1, 1],
      xLabel: "answers",
      label: `Learned weights after each of ${hist.length} answers`,
      height: 240,
    });
    lineChart(convLine, { x: hist.map((w) => w.n), series: [{ name: "convergence", values: hist.map((w) => w.convergence), colour: "#0f7a55" }], domain: [0, 1], xLabel: "answers", label: "Convergence after each answer", height: 130 });
  } else {
    replace(convChart, h("p", { class: "empty" }, "No answers yet."));
    convLine.previousSibling.hidden = true;
  }
  weightsChart(finalChart, finalW, "Final learned weights with their spread");

  drawAnswers(answersBody, rec, scene, s);
  costmapPreviews(previews, s, scene).catch((err) => replace(previews, h("p", { class: "notice error" }, err.message)));
}

/** What the belief learned about the annotator (rationality, lapse, margin, uninformed groups). */
function annotatorModel(weights) {
  const rows = annotatorModelRows(weights);
  if (!rows) return h("p", { class: "muted small" }, "The annotator model could not be read.");
  return h("div", { id: "annotator-model" },
    h("h3", { class: "sub" }, "Annotator model"),
    h("table", { class: "facts" }, h("caption", { class: "sr-only" }, "What the belief learned about the annotator"),
      h("tbody", {}, rows.map((r) => h("tr", { dataset: { fact: r.label } }, h("th", { scope: "row" }, r.label), h("td", {}, r.value))))));
}

function stat(label, value) {
  return h("div", { class: "stat" }, h("div", { class: "stat-value" }, value), h("div", { class: "stat-label" }, label));
}

const CHOICE_TEXT = { a: "A", b: "B", equal: "about equal", skip: "skipped" };

function choicePill(choice) {
  const swatch = choice === "a" || choice === "b" ? lineSwatch(`var(--traj-${choice})`, choice === "b", 18) : null;
  return h("span", { class: `choice choice-${choice}` }, swatch, CHOICE_TEXT[choice]);
}

function drawAnswers(tbody, rec, scene, session) {
  if (!rec.answers.length) {
    replace(tbody, h("tr", {}, h("td", { colspan: 4, class: "empty" }, "No answers yet.")));
    return;
  }
  const rows = rec.answers.map((a) => {
    const thumb = h("div", { class: "thumb" });
    const row = h("tr", {},
      h("td", { class: "num" }, String(a.index)),
      h("td", {}, thumb),
      h("td", {}, choicePill(a.choice)),
      h("td", { class: "num" }, fmtSeconds(a.seconds)));
    return { row, thumb, a };
  });
  replace(tbody, rows.map((r) => r.row));
  if (!scene) return;
  // Thumbnails are drawn as they scroll into view: a long session stays quick to open.
  const io = new IntersectionObserver((entries) => {
    for (const e of entries) {
      if (!e.isIntersecting) continue;
      io.unobserve(e.target);
      const { a } = rows.find((r) => r.thumb === e.target);
      const pa = rec.candidates.get(a.a_id);
      const pb = rec.candidates.get(a.b_id);
      const m = new MapView(e.target, { thumbnail: true, label: `Pair ${a.index}: trajectories A and B`, readout: false });
      m.setScene(scene);
      m.setBase(`/api/scenes/${encodeURIComponent(scene.id)}/map.png`).then(() => {
        m.setTrajectories([{ points: pa, kind: "a" }, { points: pb, kind: "b" }]);
        m.setMarkers({ start: session.start, goal: session.goal, adversary: session.adversary });
        m.fitTo([...pa, ...pb], 6);
        m.resizer.disconnect();
      });
    }
  }, { rootMargin: "200px" });
  rows.forEach((r) => io.observe(r.thumb));
}

/** Traversability, concealment and combined costmaps from this session (and its partner layer). */
async function costmapPreviews(el, s, scene) {
  const other = s.mode === "traversability" ? "concealment" : "traversability";
  const sessions = cache.sessions || (await admin(() => api.get("/api/sessions", { admin: true })));
  // The other layer comes from a session of the other mode on the same scene: the same
  // annotator's if there is one, else the one with the most answers.
  const candidates = sessions.filter((x) => x.mode === other && x.scene_id === s.scene_id && x.n_answers > 0);
  const partner = candidates.find((x) => x.annotator === s.annotator)
    || [...candidates].sort((a, b) => b.n_answers - a.n_answers)[0] || null;
  const adversary = s.adversary || partner?.adversary || null;
  const layers = { [s.mode]: { session_id: s.id } };
  if (partner) layers[other] = { session_id: partner.id };
  const make = async (context) => {
    const body = { scene_id: s.scene_id, context };
    for (const [k, v] of Object.entries(layers)) if (context[k] > 0) body[k] = v;
    if (adversary) body.adversary = adversary;
    const c = await api.post("/api/costmaps", body);
    return `/api/costmaps/${encodeURIComponent(c.id)}.png`;
  };
  const tiles = [];
  const own = s.mode === "traversability" ? { traversability: 1, concealment: 0 } : { traversability: 0, concealment: 1 };
  tiles.push({ title: `${s.mode[0].toUpperCase()}${s.mode.slice(1)} (this session)`, url: make(own) });
  if (partner && (other === "traversability" || adversary)) {
    const theirs = other === "traversability" ? { traversability: 1, concealment: 0 } : { traversability: 0, concealment: 1 };
    tiles.push({ title: `${other[0].toUpperCase()}${other.slice(1)} (${partner.annotator}'s session)`, url: make(theirs) });
    tiles.push({ title: "Combined (balance 0.5 / 0.5)", url: make({ traversability: 0.5, concealment: 0.5 }) });
  }
  const figures = await Promise.all(tiles.map(async (t) => {
    try {
      const url = await t.url;
      await loadImage(url);
      return h("figure", {}, h("img", { src: url, alt: `${t.title} costmap`, width: scene?.width, height: scene?.height }), h("figcaption", {}, h("a", { href: url }, t.title)));
    } catch (err) {
      return h("figure", {}, h("div", { class: "notice error" }, err.message), h("figcaption", {}, t.title));
    }
  }));
  if (!partner) figures.push(h("p", { class: "muted small" }, `There is no ${other} session on this scene yet; the ${other} and combined previews appear once there is one.`));
  replace(el, figures);
}

async function deleteSession(s) {
  const dialog = $("#confirm-delete");
  $("#confirm-text").textContent = `${s.annotator}'s ${s.mode} session and all its answers will be removed. This cannot be undone; export it first if you need it.`;
  dialog.returnValue = "";
  dialog.showModal();
  dialog.addEventListener("close", async () => {
    if (dialog.returnValue !== "delete") return;
    try {
      await admin(() => api.del(`/api/sessions/${encodeURIComponent(s.id)}`, { admin: true }));
      listState.selected.delete(String(s.id));
      notices.show("deleted", "ok", `${s.annotator}'s session was deleted.`, { timeoutMs: 4000 });
      location.hash = "#/";
    } catch (err) {
      notices.error(err.message);
    }
  }, { once: true });
}

// ------------------------------------------------------------------ comparing sessions
async function compareView(ids) {
  const [records, scenes] = await Promise.all([
    Promise.all(ids.map(async (id) => {
      const sid = encodeURIComponent(id);
      const [ex, w] = await Promise.all([admin(() => api.get(`/api/sessions/${sid}/export`, { admin: true })), api.get(`/api/sessions/${sid}/weights`).catch(() => null)]);
      const rec = readExport(ex);
      return { id, rec, s: rec.session, w: w || rec.weights };
    })),
    scenesById(),
  ]);
  const feats = [...new Set(records.flatMap((r) => r.w.features))];
  const modes = new Set(records.map((r) => r.s.mode));
  const chart = h("div", { id: "compare-chart" });
  const name = (r, i) => `${i + 1}. ${r.s.annotator}${modes.size > 1 ? ` (${r.s.mode})` : ""}`;
  const dot = (i) => h("span", { class: "dot", style: { background: SERIES_COLOURS[i % SERIES_COLOURS.length] } });
  // A compact matrix: rows named in full, columns by number.
  const matrix = h("table", { id: "agreement" },
    h("thead", {}, h("tr", {}, h("th", {}, "Session"), records.map((r, i) => h("th", { class: "num", title: name(r, i) }, dot(i), ` ${i + 1}`)))),
    h("tbody", {}, records.map((r, i) => h("tr", {}, h("th", { scope: "row" }, dot(i), ` ${name(r, i)}`), records.map((o, j) => {
      if (i === j) return h("td", { class: "num muted" }, "—");
      const ag = agreement(r.rec, o.rec);
      return h("td", { class: "num", title: ag.both ? `${ag.same} of ${ag.both} shared pairs answered alike` : "" },
        ag.both ? h("span", {}, h("b", {}, fmtPct(ag.fraction)), h("span", { class: "muted small" }, ` of ${ag.both}`)) : h("span", { class: "muted small" }, "none shared"));
    })))));
  replace(view,
    h("p", {}, h("a", { href: "#/" }, "← All sessions")),
    h("div", { class: "page-head" }, h("div", { class: "grow" }, h("h1", {}, `Comparing ${records.length} sessions`),
      h("p", { class: "muted small" }, [...new Set(records.map((r) => scenes[r.s.scene_id]?.name ?? `Scene ${r.s.scene_id}`))].join(", ")))),
    modes.size > 1 ? h("div", { class: "notice warn" }, "These sessions judged different things (traversability and concealment); their weights mean different things.") : null,
    h("div", { class: "compare-grid" },
      h("section", { class: "card" }, h("div", { class: "card-head" }, h("h2", {}, "Learned weights side by side"), h("span", { class: "muted small" }, "mean ± spread")), chart,
        h("ul", { class: "legend" }, records.map((r, i) => h("li", {}, dot(i), name(r, i))))),
      h("section", { class: "card" }, h("div", { class: "card-head" }, h("h2", {}, "Agreement on shared pairs")),
        h("p", { class: "muted small" }, "Pairs are shared when both sessions were shown the same two trajectories (same scene, start, goal and seed). Skips are left out."),
        h("div", { class: "table-wrap" }, matrix))));
  barChart(chart, {
    categories: feats.map(groupLabel),
    // Sessions of different scenes may not share every group: a missing one has no bar.
    series: records.map((r, i) => ({ name: name(r, i), values: feats.map((f) => r.w.mean[f] ?? null), errors: feats.map((f) => r.w.std[f] ?? 0), colour: SERIES_COLOURS[i % SERIES_COLOURS.length] })),
    domain: [-1, 1],
    label: "Learned weights of the compared sessions",
  });
}

// ------------------------------------------------------------------ a labelling link
async function newLinkView() {
  const scenes = await api.get("/api/scenes");
  const sceneSel = h("select", { id: "link-scene" });
  sceneOptions(sceneSel, scenes);
  const annotator = h("input", { id: "link-annotator", required: true, placeholder: "Who will label" });
  const mode = h("select", { id: "link-mode" }, h("option", { value: "traversability" }, "Traversability"), h("option", { value: "concealment" }, "Concealment"));
  const target = h("input", { id: "link-target", type: "number", min: 1, value: 30 });
  const pickerEl = h("div");
  const out = h("div", { class: "link-out", role: "status" });
  const form = h("form", { class: "card stack" },
    h("div", { class: "field" }, h("label", { for: "link-annotator" }, "Annotator"), annotator),
    h("div", { class: "field" }, h("label", { for: "link-scene" }, "Scene"), sceneSel),
    h("div", { class: "field" }, h("label", { for: "link-mode" }, "Mode"), mode),
    h("div", { class: "field" }, h("label", { for: "link-target" }, "Pairs to answer"), target),
    h("button", { type: "submit", class: "primary" }, "Create link"), out);
  replace(view,
    h("p", {}, h("a", { href: "#/" }, "← All sessions")),
    h("div", { class: "page-head" }, h("h1", {}, "New labelling link")),
    h("div", { class: "link-grid" }, form, h("section", { class: "card" }, h("h2", {}, "Start, goal and adversary"), pickerEl)));
  const picker = new PointPicker(pickerEl, { idPrefix: "link", maxHeight: () => Math.max(260, window.innerHeight - 260) });
  const sync = () => picker.enable(mode.value === "concealment" ? ["start", "goal", "adversary"] : ["start", "goal"]);
  const showScene = async () => { await picker.setScene(scenes.find((s) => String(s.id) === sceneSel.value)); sync(); };
  sceneSel.addEventListener("change", showScene);
  mode.addEventListener("change", sync);
  await showScene();
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const pts = picker.get();
    const body = { scene_id: sceneSel.value, annotator: annotator.value.trim(), mode: mode.value, start: pts.start, goal: pts.goal };
    if (mode.value === "concealment") body.adversary = pts.adversary;
    replace(out, h("span", { class: "spinner" }), " Making candidate trajectories…");
    try {
      const created = await api.post("/api/sessions", body);
      const link = `${location.origin}/label?session=${encodeURIComponent(created.id)}&token=${encodeURIComponent(created.token)}&target=${Number(target.value) || 30}`;
      const field = h("input", { readonly: true, value: link, "aria-label": "Labelling link", class: "grow" });
      replace(out, h("p", { class: "small" }, `Send this link to ${body.annotator}; it opens their session directly.`),
        h("div", { class: "row" }, field, h("button", { type: "button", onclick: async () => { await navigator.clipboard?.writeText(link).catch(() => field.select()); notices.show("copied", "ok", "Link copied.", { timeoutMs: 2500 }); } }, "Copy")));
      cache.sessions = null;
    } catch (err) {
      replace(out, h("div", { class: "notice error" }, err.message));
    }
  });
}

// ------------------------------------------------------------------ routing
async function route() {
  if (!adminToken.get()) {
    gate();
    return;
  }
  $("#gate").hidden = true;
  view.hidden = false;
  const hash = location.hash.replace(/^#\/?/, "");
  const [page, arg] = hash.split("/");
  view.setAttribute("aria-busy", "true");
  try {
    if (page === "session" && arg) await sessionView(decodeURIComponent(arg));
    else if (page === "compare" && arg) await compareView(arg.split(",").map(decodeURIComponent).filter(Boolean));
    else if (page === "new") await newLinkView();
    else await listView();
    document.title = `${page === "session" ? "Session" : page === "compare" ? "Compare" : "Sessions"} · Stealthnav admin`;
  } catch (err) {
    if (!(err instanceof ApiError && err.status === 401)) {
      replace(view, h("p", {}, h("a", { href: "#/" }, "← All sessions")), h("div", { class: "notice error", role: "alert" }, err.message));
    }
  } finally {
    view.setAttribute("aria-busy", "false");
    document.body.dataset.view = page || "list";
  }
}

window.addEventListener("hashchange", route);
route();
