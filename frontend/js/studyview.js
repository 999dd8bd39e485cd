// The dashboard's studies (/admin#/studies): the list, a new study, one study in depth.
//
// A study is one labelling task given to many annotators, in balanced conditions, pooled into one
// model. Its page shows who has answered how much, the pooled weights and how they moved, how far
// each annotator is trusted, how they agree, and who looks careless, with the reason in words.

import { api } from "./api.js";
import { SERIES_COLOURS, barChart, lineChart } from "./chart.js";
import { $, fmtAgo, fmtPct, groupLabel, h, replace, saveBlob } from "./dom.js";
import { costmapLegend, loadImage } from "./mapview.js";
import { PointPicker, attributionLine, sceneOptions } from "./picker.js";
import { agreementMatrix, annotatorRows, conditionProgress, curveDomain, curveSeries, inviteeNames, pooledBars, studyProgress } from "./study.js";

/** The query selections a condition may use (the session's `acquisition`). */
const ACQUISITIONS = [
  ["easy_information", "Easy information"],
  ["mutual_information", "Mutual information"],
  ["volume_removal", "Volume removal"],
  ["disagreement", "Disagreement"],
  ["regret", "Regret"],
  ["thompson", "Thompson"],
  ["random", "Random"],
];

/** How a condition's sessions describe trajectories (the session's `features`). */
const FEATURE_KINDS = [
  ["metres", "Metres of each group (default)"],
  ["thesis", "Shares of each group (thesis)"],
];

/** How often an open study's page reads its numbers again. */
const REFRESH_MS = 30000;

const acquisitionName = (value) => (ACQUISITIONS.find(([v]) => v === value) || [value, value])[1];

/**
 * The pages' shared pieces the study views need from the dashboard.
 * @typedef {{view: HTMLElement, notices: object, admin: (fn: () => Promise<any>) => Promise<any>,
 *            scenesById: () => Promise<object>, stat: (label: string, value: string) => HTMLElement}} Dashboard
 */

const sid = (id) => encodeURIComponent(id);

// ------------------------------------------------------------------ the list
/** @param {Dashboard} ui */
export async function studiesView(ui) {
  const [studies, scenes] = await Promise.all([ui.admin(() => api.get("/api/studies", { admin: true })), ui.scenesById()]);
  const body = studies.length
    ? studies.map((st) => h("tr", { class: "clickable", dataset: { id: st.id }, onclick: () => { location.hash = `#/study/${sid(st.id)}`; } },
      h("td", {}, h("a", { href: `#/study/${sid(st.id)}`, onclick: (e) => e.stopPropagation() }, st.name)),
      h("td", {}, scenes[st.scene_id]?.name ?? `Scene ${st.scene_id}`),
      h("td", {}, h("span", { class: `mode-tag ${st.mode}` }, st.mode)),
      h("td", {}, st.conditions.map((c) => c.name).join(", ")),
      h("td", { class: "num" }, String(st.n_annotators)),
      h("td", { class: "num" }, String(st.n_answers)),
      h("td", {}, meter(studyProgress(st).fraction, `${st.name}: share of the target answered`)),
      h("td", { class: "nowrap" }, fmtAgo(st.created_at))))
    : h("tr", {}, h("td", { colspan: 8, class: "empty" }, "No study yet. A study gives one labelling task to many annotators and pools their answers into one model."));
  replace(ui.view,
    h("p", {}, h("a", { href: "#/" }, "← All sessions")),
    h("div", { class: "page-head" },
      h("div", { class: "grow" }, h("h1", {}, "Studies"), h("span", { class: "muted small" }, `${studies.length} stud${studies.length === 1 ? "y" : "ies"}`)),
      h("a", { class: "button primary", href: "#/studies/new", id: "new-study" }, "New study")),
    h("div", { class: "table-wrap" }, h("table", { id: "studies-table" },
      h("caption", { class: "sr-only" }, "Studies"),
      h("thead", {}, h("tr", {}, ["Study", "Scene", "Mode", "Conditions"].map((t) => h("th", {}, t)), h("th", { class: "num" }, "Annotators"), h("th", { class: "num" }, "Answers"), h("th", {}, "Of the target"), h("th", {}, "Created"))),
      h("tbody", {}, body))));
  document.body.dataset.studiesListed = "true";
}

// ------------------------------------------------------------------ a new study
/** @param {Dashboard} ui */
export async function newStudyView(ui) {
  const scenes = await api.get("/api/scenes");
  const name = h("input", { id: "study-name", required: true, maxlength: 200, placeholder: "e.g. Forest crossing, spring" });
  const sceneSel = h("select", { id: "study-scene" });
  sceneOptions(sceneSel, scenes);
  const mode = h("select", { id: "study-mode" }, h("option", { value: "traversability" }, "Traversability"), h("option", { value: "concealment" }, "Concealment"));
  const nCandidates = h("input", { id: "study-candidates", type: "number", min: 2, max: 300, value: 15 });
  const target = h("input", { id: "study-target", type: "number", min: 1, max: 500, value: 30 });
  const repeats = h("input", { id: "study-repeats", type: "number", min: 0, max: 50, value: 2 });
  const conditions = h("div", { class: "conditions", id: "study-conditions" });
  const addCondition = (cname = "", acquisition = "") => {
    const n = conditions.children.length + 1;
    const nameInput = h("input", { class: "condition-name", value: cname, placeholder: `condition ${n}`, "aria-label": `Condition ${n} name`, maxlength: 80 });
    const acq = h("select", { class: "condition-acquisition", "aria-label": `Condition ${n} query selection` },
      h("option", { value: "" }, "Learner's default"), ACQUISITIONS.map(([v, t]) => h("option", { value: v }, t)));
    acq.value = acquisition;
    const feats = h("select", { class: "condition-features", "aria-label": `Condition ${n} features` }, FEATURE_KINDS.map(([v, t]) => h("option", { value: v }, t)));
    const row = h("div", { class: "condition-row" }, nameInput, acq,
      h("button", { type: "button", class: "ghost small", "aria-label": `Remove condition ${n}`, onclick: () => { row.remove(); } }, "✕"), feats);
    conditions.append(row);
    return row;
  };
  addCondition("default", "");
  const pickerEl = h("div");
  const status = h("div", { class: "study-status", role: "status" });
  const submit = h("button", { type: "submit", class: "primary", id: "create-study" }, "Create study");
  const form = h("form", { class: "card stack", id: "study-form", novalidate: true },
    h("div", { class: "field" }, h("label", { for: "study-name" }, "Name"), name),
    h("div", { class: "field" }, h("label", { for: "study-scene" }, "Scene"), sceneSel),
    h("div", { class: "field" }, h("label", { for: "study-mode" }, "What to judge"), mode),
    h("div", { class: "form-pair" },
      h("div", { class: "field" }, h("label", { for: "study-candidates" }, "Candidates"), nCandidates),
      h("div", { class: "field" }, h("label", { for: "study-target" }, "Answers per annotator"), target)),
    h("div", { class: "field" }, h("label", { for: "study-repeats" }, "Pairs asked again ", h("span", { class: "hint" }, "(sides swapped, to measure each annotator's consistency)")), repeats),
    h("fieldset", {}, h("legend", {}, "Conditions"),
      h("p", { class: "muted small" }, "Each condition is a name and how its sessions learn (which pair to ask next, how trajectories are described). Annotators are spread over the conditions in balance as they are invited; with one condition everyone gets the same."),
      conditions,
      h("button", { type: "button", class: "small", id: "add-condition", onclick: () => addCondition("", "random").querySelector("input").focus() }, "Add a condition")),
    h("div", { class: "row" }, submit), status);
  const attribution = h("div");
  replace(ui.view,
    h("p", {}, h("a", { href: "#/studies" }, "← All studies")),
    h("div", { class: "page-head" }, h("div", { class: "grow" }, h("h1", {}, "New study"),
      h("p", { class: "muted small" }, "Every annotator of the study sees the same candidate trajectories, so that their answers can be pooled and compared."))),
    h("div", { class: "link-grid" }, form, h("section", { class: "card" }, h("h2", { id: "study-points-title" }, "Start, goal and adversary"), pickerEl, attribution)));
  const picker = new PointPicker(pickerEl, { idPrefix: "study", maxHeight: () => Math.max(260, window.innerHeight - 260) });
  const sync = () => {
    const concealment = mode.value === "concealment";
    picker.enable(concealment ? ["start", "goal", "adversary"] : ["start", "goal"]);
    $("#study-points-title").textContent = concealment ? "Start, goal and adversary" : "Start and goal";
  };
  const showScene = async () => {
    const summary = scenes.find((s) => String(s.id) === sceneSel.value);
    replace(attribution, attributionLine(summary));
    await picker.setScene(summary);
    sync();
  };
  sceneSel.addEventListener("change", showScene);
  mode.addEventListener("change", sync);
  name.focus();
  await showScene();

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    replace(status);
    if (!name.value.trim()) {
      replace(status, h("div", { class: "notice error" }, "Give the study a name, so that annotators and exports can tell it from others."));
      name.focus();
      return;
    }
    const conds = [...conditions.querySelectorAll(".condition-row")].map((row, i) => {
      const c = { name: row.querySelector(".condition-name").value.trim() || `condition ${i + 1}`, features: row.querySelector(".condition-features").value };
      // Left out, the condition's sessions take their learner's own query selection.
      const acquisition = row.querySelector(".condition-acquisition").value;
      if (acquisition) c.acquisition = acquisition;
      return c;
    });
    const pts = picker.get();
    const body = {
      name: name.value.trim(),
      scene_id: sceneSel.value,
      mode: mode.value,
      start: pts.start,
      goal: pts.goal,
      n_candidates: Number(nCandidates.value) || 15,
      target_answers: Number(target.value) || 30,
      repeats: Number.isFinite(repeats.valueAsNumber) ? repeats.valueAsNumber : 2,
    };
    if (conds.length) body.conditions = conds;
    if (mode.value === "concealment") body.adversary = pts.adversary;
    submit.disabled = true;
    replace(status, h("span", { class: "spinner" }), " Making the study's candidate trajectories…");
    try {
      const created = await ui.admin(() => api.post("/api/studies", body, { admin: true }));
      picker.map.destroy();
      ui.notices.show("study-made", "ok", `The study “${created.name}” is ready; invite its annotators.`, { timeoutMs: 5000 });
      location.hash = `#/study/${sid(created.id)}`;
    } catch (err) {
      replace(status, h("div", { class: "notice error" }, err.message));
      const which = ["adversary", "start", "goal"].find((p) => new RegExp(`\\b${p}\\b`, "i").test(err.message));
      if (which && picker.enabled.has(which)) picker.select(which);
    } finally {
      submit.disabled = false;
    }
  });
}

// ------------------------------------------------------------------ one study
/** @param {Dashboard} ui */
export async function studyView(ui, id) {
  const base = `/api/studies/${sid(id)}`;
  const [study, scenes] = await Promise.all([ui.admin(() => api.get(base, { admin: true })), ui.scenesById()]);
  const scene = scenes[study.scene_id];
  const invite = inviteCard(ui, study, () => drawModel());
  const statsEl = h("div", { class: "stats", id: "study-stats" });
  const flagsEl = h("div", { id: "study-flags" });
  const reading = () => h("p", { class: "muted" }, h("span", { class: "spinner" }), " Reading the study…");
  const progressEl = h("div", { id: "study-progress" }, reading());
  const pooledEl = h("div", { id: "pooled-weights" }, reading());
  const pooledNote = h("p", { class: "muted small pooled-note", id: "pooled-note", role: "status", hidden: true });
  const costmapEl = h("div", { id: "study-costmap", class: "study-costmap" });
  const conditionCurves = h("div", { class: "condition-curves", id: "condition-curves" });
  const curveNote = h("p", { class: "muted small curve-note", id: "curve-note", hidden: true });
  const individualEl = h("div", { id: "annotator-weights" });
  const matrixEl = h("div", { id: "agreement-matrix" });
  const exportJson = h("button", { type: "button", id: "study-export-json", onclick: () => download(ui, `${base}/export`, `study-${id}.json`) }, "Export JSON");
  const exportCsv = h("button", { type: "button", id: "study-export-csv", onclick: () => download(ui, `${base}/answers.csv`, `study-${id}-answers.csv`) }, "Answers CSV");

  replace(ui.view,
    h("p", {}, h("a", { href: "#/studies" }, "← All studies")),
    h("div", { class: "page-head" },
      h("div", { class: "grow" }, h("h1", {}, study.name),
        h("p", { class: "muted small" }, [
          `${scene ? scene.name : `Scene ${study.scene_id}`} · ${study.mode} · ${study.n_candidates} candidates · ${study.target_answers} answers per annotator`,
          ` · start [${study.start.join(", ")}] → goal [${study.goal.join(", ")}]`,
          study.adversary ? ` · adversary [${study.adversary.join(", ")}]` : "",
        ].join(""))),
      h("div", { class: "row actions" }, exportJson, exportCsv,
        h("button", { type: "button", id: "study-refresh", onclick: () => drawModel({ curve: true }).catch((err) => ui.notices.error(err.message)) }, "Refresh"),
        h("button", { type: "button", class: "danger", id: "study-delete", onclick: () => deleteStudy(ui, latest) }, "Delete"))),
    statsEl,
    flagsEl,
    h("div", { class: "study-grid", id: "study-grid" },
      h("section", { class: "card area-progress", "aria-labelledby": "progress-title" },
        h("div", { class: "card-head" }, h("h2", { id: "progress-title" }, "Progress and quality"), h("span", { class: "muted small" }, "per condition and annotator")),
        progressEl),
      invite,
      h("section", { class: "card area-pooled", "aria-labelledby": "pooled-title" },
        h("div", { class: "card-head" }, h("h2", { id: "pooled-title" }, "Pooled weights"), h("span", { class: "muted small" }, "mean ± spread, every annotator weighed by reliability")),
        pooledNote, pooledEl,
        h("h3", { class: "sub" }, "The costmap they make"), costmapEl, attributionLine(scene)),
      h("section", { class: "card area-conditions", "aria-labelledby": "conditions-title" },
        h("div", { class: "card-head" }, h("h2", { id: "conditions-title" }, "Learning curve per condition"),
          h("span", { class: "muted small" }, "the condition's pooled weights after each of its answers; band = spread")),
        curveNote, conditionCurves),
      h("section", { class: "card area-agreement", "aria-labelledby": "agreement-title" },
        h("div", { class: "card-head" }, h("h2", { id: "agreement-title" }, "Agreement on shared pairs")),
        matrixEl),
      h("section", { class: "card area-individual", "aria-labelledby": "individual-title" },
        h("div", { class: "card-head" }, h("h2", { id: "individual-title" }, "Each annotator's own weights")),
        individualEl)));

  // The learning curves refit the pooled model after every few answers: far slower than the
  // rest (seconds for a full study), so they are drawn on their own, when the page opens and on
  // "Refresh", and say when the answers have moved on since.
  let latest = study;
  let curveAt = null;
  let curving = null;
  function drawCurveNow() {
    if (curving) return curving;
    const st = latest;
    drawCostmap(costmapEl, st);
    replace(curveNote, h("span", { class: "spinner" }), " Fitting the pooled model after each answer…");
    curveNote.hidden = false;
    curving = ui.admin(() => api.get(`${base}/curve`, { admin: true }))
      .then((curve) => {
        drawCurves(conditionCurves, curve, st);
        curveAt = st.n_answers;
        curveNote.hidden = true;
        document.body.dataset.curveDrawn = String(st.n_answers);
      })
      .catch((err) => replace(curveNote, h("span", { class: "notice error" }, err.message)))
      .finally(() => { curving = null; });
    return curving;
  }
  function noteStaleCurve() {
    if (curving || curveAt === null || curveAt === latest.n_answers) return;
    replace(curveNote, `Drawn at ${curveAt} answers; there are ${latest.n_answers} now. `,
      h("button", { type: "button", class: "small", id: "redraw-curves", onclick: () => drawCurveNow() }, "Redraw the curves"));
    curveNote.hidden = false;
  }

  let drawing = null;
  /** Read and draw everything but the curves; with `curve`, the curves after it. */
  async function drawModel({ curve = false } = {}) {
    if (!drawing) drawing = redraw().finally(() => { drawing = null; });
    await drawing;
    if (curve) drawCurveNow();
    else noteStaleCurve();
  }
  // The pooled model is refitted in the background after every answer (a second or more for a
  // busy study): the page asks whether the fit of the answers stored now is ready, draws the rest
  // at once, says the pooled weights are being updated, and draws them when their fit ends.
  let shownWeights = null;
  async function redraw() {
    ui.view.setAttribute("aria-busy", "true");
    try {
      const [st, status, agreement] = await Promise.all([
        ui.admin(() => api.get(base, { admin: true })),
        ui.admin(() => api.get(`${base}/weights/status`, { admin: true })),
        ui.admin(() => api.get(`${base}/agreement`, { admin: true })),
      ]);
      latest = st;
      if (!status.ready) {
        drawAll(st, shownWeights, agreement);
        replace(pooledNote, h("span", { class: "spinner" }), ` ${status.message}`);
        pooledNote.hidden = false;
        document.body.dataset.pooledUpdating = String(status.n_answers);
      }
      let weights;
      try {
        weights = await ui.admin(() => api.get(`${base}/weights`, { admin: true }));
      } catch (err) {
        replace(pooledNote, h("span", { class: "notice error" }, `The pooled weights could not be updated: ${err.message}`));
        pooledNote.hidden = false;
        delete document.body.dataset.pooledUpdating;
        return;
      }
      shownWeights = weights;
      pooledNote.hidden = true;
      delete document.body.dataset.pooledUpdating;
      drawAll(st, weights, agreement);
      document.body.dataset.studyDrawn = String(st.n_answers);
    } finally {
      ui.view.setAttribute("aria-busy", "false");
    }
  }
  /** Everything but the curves; `weights` null while the study's first fit runs. */
  function drawAll(st, weights, agreement) {
    const rows = annotatorRows(st, weights, agreement);
    drawStats(ui, statsEl, st, weights, agreement, rows);
    drawFlags(flagsEl, rows);
    drawProgress(progressEl, st, rows);
    if (weights) {
      drawPooled(pooledEl, weights);
      drawIndividual(individualEl, weights, rows);
    } else {
      replace(pooledEl, h("p", { class: "muted" }, "They appear when their first fit ends."));
      replace(individualEl, h("p", { class: "muted" }, "They appear with the pooled weights."));
    }
    drawAgreement(matrixEl, agreement, rows);
  }
  await drawModel({ curve: true });
  // While the study is open its numbers follow the annotators' answers on their own.
  const timer = setInterval(() => {
    if (!statsEl.isConnected) clearInterval(timer);
    else if (!document.hidden) drawModel().catch((err) => ui.notices.error(err.message));
  }, REFRESH_MS);
}

/**
 * The costmap of the study's pooled model (a `{"study_id"}` layer), as the robot would plan on
 * it, with its downloads.
 */
async function drawCostmap(el, study) {
  if (!study.n_answers) {
    replace(el, h("p", { class: "muted small" }, "It appears once the annotators have answered."));
    return;
  }
  replace(el, h("p", { class: "muted small" }, h("span", { class: "spinner" }), " Building the costmap…"));
  const body = {
    scene_id: study.scene_id,
    [study.mode]: { study_id: study.id },
    context: study.mode === "concealment" ? { traversability: 0, concealment: 1 } : { traversability: 1, concealment: 0 },
  };
  if (study.adversary) body.adversary = study.adversary;
  try {
    const c = await api.post("/api/costmaps", body);
    const base = `/api/costmaps/${sid(c.id)}`;
    await loadImage(`${base}.png`);
    replace(el,
      h("img", { src: `${base}.png`, alt: `The ${study.mode} costmap of the pooled weights`, width: c.width, height: c.height }),
      costmapLegend(),
      h("p", { class: "small downloads" }, "Download: ",
        h("a", { href: `${base}.png` }, "PNG"), " · ", h("a", { href: `${base}.npy` }, "NPY"), " · ",
        h("a", { href: `${base}/ros.zip` }, "ROS map_server zip"), " · ", h("a", { href: `${base}/nav2.zip` }, "Nav2 bundle")));
  } catch (err) {
    replace(el, h("p", { class: "notice error" }, err.message));
  }
}

/** Ask, then delete the study with its invitations and their sessions. */
function deleteStudy(ui, study) {
  const dialog = $("#confirm-delete");
  const title = $("#confirm-title");
  const before = title.textContent;
  title.textContent = "Delete this study?";
  $("#confirm-text").textContent = `“${study.name}”, its ${study.n_annotators} invitation${study.n_annotators === 1 ? "" : "s"} and their sessions with all ${study.n_answers} answers will be removed, and the links stop working. This cannot be undone; export it first if you need it.`;
  dialog.returnValue = "";
  dialog.showModal();
  dialog.addEventListener("close", async () => {
    title.textContent = before;
    if (dialog.returnValue !== "delete") return;
    try {
      await ui.admin(() => api.del(`/api/studies/${sid(study.id)}`, { admin: true }));
      ui.notices.show("deleted", "ok", `The study “${study.name}” was deleted.`, { timeoutMs: 4000 });
      location.hash = "#/studies";
    } catch (err) {
      ui.notices.error(err.message);
    }
  }, { once: true });
}

async function download(ui, path, filename) {
  try {
    const blob = await ui.admin(() => api.blob(path, { admin: true }));
    saveBlob(blob, filename);
  } catch (err) {
    ui.notices.error(err.message);
  }
}

function inviteCard(ui, study, onInvited) {
  const names = h("textarea", { id: "invite-names", rows: 3, placeholder: "One name per line (or separated by commas)", "aria-describedby": "invite-hint" });
  const out = h("div", { class: "invite-out", id: "invite-links", role: "status" });
  const button = h("button", { type: "submit", class: "primary", id: "invite-button" }, "Invite");
  const form = h("form", { class: "stack", id: "invite-form" },
    h("div", { class: "field" }, h("label", { for: "invite-names" }, "Annotators to invite"), names,
      h("span", { class: "hint", id: "invite-hint" }, "Each gets a labelling link of their own; conditions are assigned in balance.")),
    h("div", { class: "row" }, button), out);
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const { names: list, repeated } = inviteeNames(names.value);
    if (!list.length) {
      replace(out, h("div", { class: "notice error" }, "Type at least one annotator's name."));
      names.focus();
      return;
    }
    button.disabled = true;
    replace(out, h("span", { class: "spinner" }), ` Inviting ${list.length}…`);
    try {
      const made = await ui.admin(() => api.post(`/api/studies/${sid(study.id)}/invitations`, { annotators: list }, { admin: true }));
      names.value = "";
      replace(out,
        repeated.length ? h("p", { class: "muted small" }, `Typed twice, invited once: ${repeated.join(", ")}.`) : null,
        h("p", { class: "small" }, "Send each annotator their own link; it opens their session directly. A link is shown here only once."),
        h("ul", { class: "invite-list" }, made.map((inv) => {
          const link = new URL(inv.url, location.origin).href;
          const field = h("input", { readonly: true, value: link, "aria-label": `Labelling link of ${inv.annotator}`, class: "grow invite-link", dataset: { annotator: inv.annotator } });
          return h("li", {}, h("div", { class: "invite-who" }, h("b", {}, inv.annotator), h("span", { class: "muted small" }, ` · ${inv.condition}`)),
            h("div", { class: "row" }, field, h("button", { type: "button", class: "small", onclick: async () => {
              await navigator.clipboard?.writeText(link).catch(() => field.select());
              ui.notices.show("copied", "ok", `${inv.annotator}'s link copied.`, { timeoutMs: 2500 });
            } }, "Copy")));
        })));
      onInvited();
    } catch (err) {
      replace(out, h("div", { class: "notice error" }, err.message));
    } finally {
      button.disabled = false;
    }
  });
  return h("section", { class: "card area-invite", "aria-labelledby": "invite-title" },
    h("div", { class: "card-head" }, h("h2", { id: "invite-title" }, "Invite annotators")), form);
}

function drawStats(ui, el, study, weights, agreement, rows) {
  const flagged = rows.filter((r) => r.reasons.length).length;
  replace(el,
    ui.stat("Annotators", String(study.n_annotators)),
    ui.stat("Answers", String(study.n_answers)),
    ui.stat("Krippendorff's α", agreement.krippendorff_alpha === null ? "—" : agreement.krippendorff_alpha.toFixed(2)),
    ui.stat("Conditions", String(study.conditions.length)),
    ui.stat("Flagged", String(flagged)));
}

function drawFlags(el, rows) {
  const flagged = rows.filter((r) => r.reasons.length);
  replace(el, flagged.length
    ? h("div", { class: "notice warn flags", role: "status" }, h("div", { class: "notice-text" },
      h("b", {}, `${flagged.length} annotator${flagged.length === 1 ? "" : "s"} to look at`),
      h("ul", {}, flagged.map((r) => h("li", { dataset: { annotator: r.annotator } }, h("b", {}, r.annotator), ": ", r.reasons.join(" "))))))
    : null);
}

function meter(fraction, label) {
  const pct = fraction === null ? 0 : Math.round(100 * fraction);
  return h("div", { class: "conv" }, h("div", { class: "meter", role: "meter", "aria-label": label, "aria-valuemin": 0, "aria-valuemax": 100, "aria-valuenow": pct },
    h("span", { style: { width: `${pct}%` } })), h("span", { class: "mono small" }, fraction === null ? "—" : `${pct}%`));
}

function drawProgress(el, study, rows) {
  const perCondition = conditionProgress(rows, study.conditions, study.target_answers);
  const condTable = h("table", { id: "condition-progress" },
    h("thead", {}, h("tr", {}, h("th", {}, "Condition"), h("th", {}, "Learner"), h("th", { class: "num" }, "Annotators"), h("th", { class: "num" }, "Answers"), h("th", {}, "Of the target"))),
    h("tbody", {}, perCondition.map((c) => {
      const cond = study.conditions.find((x) => x.name === c.name);
      return h("tr", { dataset: { condition: c.name } }, h("td", {}, c.name), h("td", {}, acquisitionName(cond.acquisition), h("span", { class: "muted small" }, ` · ${cond.feature_kind}`)),
        h("td", { class: "num" }, String(c.annotators)), h("td", { class: "num" }, String(c.answers)), h("td", {}, meter(c.progress.fraction, `${c.name}: share of the target answered`)));
    })));
  const annTable = h("table", { id: "annotator-progress" },
    h("thead", {}, h("tr", {}, h("th", {}, "Annotator"), h("th", {}, "Condition"), h("th", {}, "Answers"), h("th", {}, "Reliability"), h("th", { class: "num" }, "Consistency"), h("th", { class: "num" }, "Agreement"))),
    h("tbody", {}, rows.length ? rows.map((r) => {
      return h("tr", { dataset: { annotator: r.annotator }, class: r.reasons.length ? "flagged" : "" },
        h("td", {}, h("a", { href: `#/session/${sid(r.session_id)}` }, r.annotator), r.reasons.length ? h("span", { class: "flag", title: r.reasons.join(" ") }, " ⚑ flagged") : null),
        h("td", {}, r.condition ?? "—"),
        h("td", { class: "answers-cell" }, h("div", { class: "cell-line" }, h("span", { class: "mono small" }, `${r.answers} / ${r.progress.target}`), meter(r.progress.fraction, `${r.annotator}: answers of the target`))),
        h("td", { class: "reliability" }, r.reliability === null ? h("span", { class: "muted small", title: "No informative answer yet" }, "—") : meter(r.reliability, `${r.annotator}: reliability`)),
        h("td", { class: "num consistency" }, r.consistency === null ? h("span", { class: "muted small", title: "No repeated pair answered yet" }, "—") : fmtPct(r.consistency)),
        h("td", { class: "num" }, r.agreement && r.agreement.shared ? h("span", { title: `${r.agreement.same} of ${r.agreement.shared} shared pairs answered alike` }, fmtPct(r.agreement.fraction)) : h("span", { class: "muted small" }, "—")));
    }) : h("tr", {}, h("td", { colspan: 6, class: "empty" }, "Nobody is invited yet."))));
  replace(el, h("div", { class: "table-wrap" }, condTable), h("div", { class: "table-wrap" }, annTable),
    h("p", { class: "muted small" }, "Reliability: how far the pooled model trusts the annotator's answers. Consistency: the share of repeated pairs answered the same way. Agreement: with the other annotators, on the pairs both answered."));
}

function drawPooled(el, weights) {
  if (!weights.n_answers) {
    replace(el, h("p", { class: "empty" }, "No answers yet."));
    return;
  }
  const bars = pooledBars(weights, groupLabel);
  barChart(el, {
    categories: bars.categories,
    series: [{ name: "pooled", values: bars.values, errors: bars.errors, colour: "#1d3b53" }],
    domain: [-1, 1],
    label: `Pooled weights of ${weights.n_annotators} annotators, ${weights.n_answers} answers`,
  });
}

function drawCurves(el, curve, study) {
  const feats = curve.features;
  const figures = study.conditions.map((c) => {
    const points = curve.conditions[c.name] || [];
    const chart = h("div", { class: "condition-curve", dataset: { condition: c.name } });
    if (!points.length) replace(chart, h("p", { class: "muted small" }, "No answers in this condition yet."));
    const fig = h("figure", {}, h("figcaption", {}, h("b", {}, c.name), h("span", { class: "muted small" }, ` · ${acquisitionName(c.acquisition)} · ${c.n_annotators} annotator${c.n_annotators === 1 ? "" : "s"}`)), chart);
    return { fig, chart, points, c };
  });
  replace(el, figures.map((f) => f.fig));
  const domain = curveDomain(curve.conditions, feats);
  for (const { chart, points, c } of figures) {
    if (!points.length) continue;
    lineChart(chart, {
      ...curveSeries(points, feats, groupLabel),
      domain,
      xLabel: "answers in this condition",
      label: `Pooled weights of condition ${c.name} after each of its answers`,
      height: 220,
    });
  }
}

function drawAgreement(el, agreement, rows) {
  const names = rows.map((r) => r.annotator);
  const alpha = agreement.krippendorff_alpha;
  const cells = agreementMatrix(agreement.pairs, names);
  const dot = (i) => h("span", { class: "dot", style: { background: SERIES_COLOURS[i % SERIES_COLOURS.length] } });
  const table = h("table", { id: "study-agreement" },
    h("thead", {}, h("tr", {}, h("th", {}, "Annotator"), names.map((n, i) => h("th", { class: "num", title: n }, dot(i), ` ${i + 1}`)))),
    h("tbody", {}, names.map((n, i) => h("tr", { dataset: { annotator: n } }, h("th", { scope: "row" }, dot(i), ` ${i + 1}. ${n}`), cells[i].map((c) => {
      if (c === null) return h("td", { class: "num muted" }, "—");
      if (!c.shared) return h("td", { class: "num muted", dataset: { shared: 0 }, title: "No pair answered by both yet" }, "·");
      return h("td", { class: "num heat", dataset: { shared: c.shared }, style: { background: heat(c.fraction) }, title: `${c.same} of ${c.shared} shared pairs answered alike` },
        h("b", {}, fmtPct(c.fraction)), h("span", { class: "muted small of" }, ` of ${c.shared}`));
    })))));
  replace(el,
    h("p", { class: "alpha", id: "study-alpha" }, "Krippendorff's α ", h("b", {}, alpha === null ? "—" : alpha.toFixed(2)),
      h("span", { class: "muted small" }, alpha === null ? " (no pair answered by two annotators yet)" : ` · ${alphaWords(alpha)}`)),
    names.length ? h("div", { class: "table-wrap" }, table) : null,
    h("p", { class: "muted small" }, "A cell: the share of the pairs both annotators answered that they answered alike, and how many pairs they share (· none yet). Every annotator sees the same candidates, so pairs recur; a pair shown the other way round counts as the same. Skips are left out."));
}

/** A cell's tint: orange where two annotators mostly disagree, green where they agree. */
function heat(fraction) {
  const hue = Math.round(30 + 110 * fraction);
  return `hsl(${hue} 70% 93%)`;
}

/** Krippendorff's own reading of α: ≥ 0.8 reliable, ≥ 0.667 tentative, below that not. */
function alphaWords(alpha) {
  if (alpha >= 0.8) return "the annotators agree well";
  if (alpha >= 0.667) return "tentative agreement";
  if (alpha > 0) return "weak agreement";
  return "no agreement beyond chance";
}

function drawIndividual(el, weights, rows) {
  if (!rows.length || !weights.n_answers) {
    replace(el, h("p", { class: "empty" }, "No answers yet."));
    return;
  }
  const feats = weights.features;
  const series = [{ name: "pooled", values: feats.map((f) => weights.mean[f]), colour: "#1d3b53" },
    ...rows.map((r, i) => ({ r, i })).filter(({ r }) => weights.annotators[r.annotator]).map(({ r, i }) => ({
      name: r.annotator, values: feats.map((f) => weights.annotators[r.annotator].mean[f] ?? null), colour: SERIES_COLOURS[i % SERIES_COLOURS.length],
    }))];
  const chart = h("div", { class: "individual-chart" });
  replace(el, chart, h("ul", { class: "legend" }, series.map((se) => h("li", {}, h("span", { class: "dot", style: { background: se.colour } }), se.name))));
  barChart(chart, { categories: feats.map(groupLabel), series, domain: [-1, 1], label: "Each annotator's own weights beside the pooled ones" });
}
