// The annotator's page (/label): start a session, answer pairs by keyboard, see progress.

import { ApiError, api } from "./api.js";
import { weightsChart } from "./chart.js";
import { $, fmtPct, h, replace } from "./dom.js";
import { MapView, costmapLegend, mapLegend } from "./mapview.js";
import { Notices } from "./notices.js";
import { PointPicker, attributionLine, loadScenes, sceneOptions } from "./picker.js";
import { CONVERGED, isDoublePress, isFinished, keyAction } from "./labelling.js";
import { queryConflict } from "./records.js";

const QUESTION = {
  traversability: ["Which path would you rather drive?", "Better = faster and safer to get from start to goal."],
  concealment: ["Which path stays better hidden from the adversary?", "Better = less of the path in the adversary's line of sight (the faint tint)."],
};

const notices = new Notices($("#notices"));
notices.watch(api);

const store = {
  key: (id) => `stealthnav.session.${id}`,
  load(id) {
    try { return JSON.parse(localStorage.getItem(this.key(id))) || null; } catch { return null; }
  },
  save(id, value) { localStorage.setItem(this.key(id), JSON.stringify(value)); },
  pendingKey: (id) => `stealthnav.pending.${id}`,
};

const state = {
  session: null, // {id, token, scene_id, mode, annotator, target, start, goal, adversary}
  scene: null,
  query: null,
  weights: null,
  pending: null, // {query_id, choice}
  lastPress: { choice: null, at: 0 },
  busy: false,
  finished: false,
  zoomed: true,
  map: null,
  firstDrawn: false,
};

function show(section) {
  for (const id of ["start", "labelling", "done", "fatal"]) $(`#${id}`).hidden = id !== section;
}

// ------------------------------------------------------------------ start
async function startForm() {
  show("start");
  const form = $("#start-form");
  const name = $("#annotator");
  name.value = localStorage.getItem("stealthnav.annotator") || "";
  const picker = new PointPicker($("#picker"), { maxHeight: () => Math.max(260, window.innerHeight - 230), idPrefix: "label" });
  const sceneSel = $("#scene");
  const modeHint = $("#mode-hint");
  const mode = () => form.querySelector("input[name=mode]:checked").value;
  const syncMode = () => {
    picker.enable(mode() === "concealment" ? ["start", "goal", "adversary"] : ["start", "goal"]);
    $("#points-title").textContent = mode() === "concealment" ? "Start, goal and adversary" : "Start and goal";
    modeHint.textContent = QUESTION[mode()][1];
  };
  form.querySelectorAll("input[name=mode]").forEach((r) => r.addEventListener("change", syncMode));
  syncMode();
  name.focus();

  let scenes = [];
  try {
    scenes = await loadScenes();
  } catch (err) {
    notices.error(err.message);
    return;
  }
  if (!scenes.length) {
    notices.error("The server has no scene yet; an admin must add one before labelling can start.");
    return;
  }
  sceneOptions(sceneSel, scenes);
  const showScene = async () => {
    const summary = scenes.find((s) => String(s.id) === sceneSel.value);
    replace($("#start-attribution"), attributionLine(summary));
    try {
      await picker.setScene(summary);
      syncMode();
    } catch (err) {
      notices.error(err.message);
    }
  };
  sceneSel.addEventListener("change", showScene);
  showScene();

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    notices.clear("error");
    const annotator = name.value.trim();
    if (!annotator) {
      notices.error("Please enter your name, so that your answers can be told from others'.");
      name.focus();
      return;
    }
    const points = picker.get();
    const body = {
      scene_id: sceneSel.value,
      annotator,
      mode: mode(),
      start: points.start,
      goal: points.goal,
      n_candidates: Number($("#n-candidates").value) || 15,
      seed: Number($("#seed").value) || 0,
    };
    // Left out, the session takes its learner's acquisition.
    if ($("#acquisition").value) body.acquisition = $("#acquisition").value;
    if (body.mode === "concealment") body.adversary = points.adversary;
    const button = $("#start-button");
    button.disabled = true;
    $("#start-status").replaceChildren(h("span", { class: "spinner" }), " Making candidate trajectories…");
    try {
      const created = await api.post("/api/sessions", body);
      localStorage.setItem("stealthnav.annotator", annotator);
      const session = { ...body, ...created, target: Number($("#target").value) || 30 };
      store.save(created.id, session);
      history.replaceState(null, "", `/label?session=${encodeURIComponent(created.id)}`);
      picker.map.destroy();
      await openSession(session);
    } catch (err) {
      notices.error(err.message);
      // A refused point: select it, so that the next click on the map moves it.
      const which = ["adversary", "start", "goal"].find((p) => new RegExp(`\\b${p}\\b`, "i").test(err.message));
      if (which && picker.enabled.has(which)) picker.select(which);
    } finally {
      button.disabled = false;
      $("#start-status").textContent = "";
    }
  });
}

// ------------------------------------------------------------------ labelling
async function resume(id, tokenFromLink, targetFromLink) {
  const saved = store.load(id) || {};
  const token = tokenFromLink || saved.token;
  if (tokenFromLink) {
    // The token stays in this browser only, not in the address bar or history.
    history.replaceState(null, "", `/label?session=${encodeURIComponent(id)}`);
  }
  if (!token) {
    fatal("This link has no session token. Ask the admin for the full link (it ends with &token=…).");
    return;
  }
  let summary;
  try {
    summary = await api.get(`/api/sessions/${encodeURIComponent(id)}`);
  } catch (err) {
    fatal(err.message);
    return;
  }
  const session = { ...saved, ...summary, id, token, target: targetFromLink || saved.target || 30 };
  store.save(id, session);
  await openSession(session);
}

function fatal(text) {
  show("fatal");
  $("#fatal-text").textContent = text;
}

async function openSession(session) {
  state.session = session;
  show("labelling");
  const [q, hint] = QUESTION[session.mode] || QUESTION.traversability;
  $("#question").textContent = q;
  $("#question-hint").textContent = hint;
  $("#n-target").textContent = ` / ${session.target}`;
  $("#who").textContent = [session.annotator, session.mode].filter(Boolean).join(" · ");
  const weightsHint = "Higher = preferred terrain, relative to the average group. Whiskers show the spread.";
  $("#weights-hint").textContent = session.mode === "concealment"
    ? "Higher = a better concealer. Bars show the mean, whiskers the spread."
    : weightsHint;
  replace($("#pair-legend"), mapLegend(session.mode === "concealment" ? ["a", "b", "start", "goal", "adversary", "visible"] : ["a", "b", "start", "goal"]));
  const compact = window.matchMedia("(max-width: 900px)").matches;
  if (compact) $("#view3d").open = false;
  $("#view3d").addEventListener("toggle", () => loadViewer());

  state.map = new MapView($("#pair-map"), { label: "Map of the two trajectories", maxHeight: () => Math.max(240, window.innerHeight - (compact ? 260 : 240)) });
  const sid = encodeURIComponent(session.id);
  const scenePromise = api.get(`/api/scenes/${encodeURIComponent(session.scene_id)}`);
  const queryPromise = sendPendingThen(fetchQuery);
  const weightsPromise = api.get(`/api/sessions/${sid}/weights`).catch(() => null);
  try {
    state.scene = await scenePromise;
    state.map.setScene(state.scene);
    replace($("#pair-attribution"), attributionLine(state.scene));
    const base = state.map.setBase(`/api/scenes/${encodeURIComponent(session.scene_id)}/map.png`);
    if (session.mode === "concealment" && session.adversary) {
      api.post(`/api/scenes/${encodeURIComponent(session.scene_id)}/visibility`, { adversary: session.adversary })
        .then((vis) => state.map.setOverlay(vis.image, 0.85))
        .catch((err) => notices.show("visibility", "warn", `The visible region cannot be shown: ${err.message}`));
    }
    const [query, weights] = await Promise.all([queryPromise, weightsPromise, base]);
    if (weights) showProgress(weights);
    showQuery(query);
  } catch (err) {
    handleQueryError(err);
  }
}

/** Send an answer kept from before a reload, then do `next`. */
async function sendPendingThen(next) {
  let kept = null;
  try { kept = JSON.parse(localStorage.getItem(store.pendingKey(state.session.id))); } catch { kept = null; }
  if (kept && kept.query_id) {
    try {
      await postAnswer(kept);
      notices.show("kept", "ok", "Your last answer from before was saved.", { timeoutMs: 4000 });
    } catch (err) {
      // A 409 means it is no longer the current pair (already stored or undone): nothing to resend.
      if (!(err instanceof ApiError && err.status === 409)) throw err;
    } finally {
      localStorage.removeItem(store.pendingKey(state.session.id));
    }
  }
  return next();
}

function handleQueryError(err) {
  if (err.complete) {
    // Every pair has been asked: the session is complete.
    finish(err.message);
    return;
  }
  notices.error(err.message);
}

/** The pair to show now; a session busy with another request is asked again shortly. */
async function fetchQuery() {
  const sid = encodeURIComponent(state.session.id);
  for (let attempt = 1; ; attempt += 1) {
    try {
      // Asking for the pair again is harmless, so a lost connection is waited out.
      return await api.get(`/api/sessions/${sid}/query`, { keep: true });
    } catch (err) {
      // A 409 is either "no pair left" (the session is complete) or "busy, try again": the
      // body's status says which.
      const kind = err instanceof ApiError && err.status === 409 ? queryConflict(err.body) : null;
      if (kind === null) throw err;
      if (kind === "complete") {
        err.complete = true;
        throw err;
      }
      if (attempt >= 4) throw err;
      await new Promise((r) => setTimeout(r, 300 * attempt));
    }
  }
}

function showQuery(query) {
  state.query = query;
  const points = [...query.a.points, ...query.b.points];
  const s = state.session;
  state.map.setMarkers({ start: s.start, goal: s.goal, adversary: s.mode === "concealment" ? s.adversary : null });
  state.map.setTrajectories([
    { points: query.a.points, kind: "a", label: "A" },
    { points: query.b.points, kind: "b", label: "B" },
  ]);
  const marks = [...points, ...(s.adversary && s.mode === "concealment" ? [s.adversary] : [])];
  state.map.fitTo(state.zoomed ? marks : null);
  $("#pair-index").textContent = `Pair ${query.index + 1}`;
  document.querySelectorAll(".answer[data-choice]").forEach((b) => b.classList.remove("chosen"));
  if (!state.firstDrawn) {
    state.firstDrawn = true;
    performance.mark("first-pair-drawn");
    document.body.dataset.firstPair = "drawn";
  }
  document.body.dataset.queryId = query.query_id;
  loadViewer();
}

function viewerUrl(queryId) {
  return `/viewer?playbackPath=${encodeURIComponent(`/api/queries/${encodeURIComponent(queryId)}/scene.viser`)}`;
}

function loadViewer({ replay = false } = {}) {
  const details = $("#view3d");
  if (!details.open || !state.query) return;
  const frame = $("#view3d-frame");
  const url = viewerUrl(state.query.query_id);
  let iframe = frame.querySelector("iframe");
  if (!iframe) {
    iframe = h("iframe", { title: "3D view of both trajectories", tabindex: "-1", loading: "lazy" });
    frame.replaceChildren(iframe);
  }
  if (iframe.dataset.src !== url || replay) {
    iframe.dataset.src = url;
    // Replaying restarts the recording from its beginning.
    iframe.src = replay ? `${url}&replay=${Date.now()}` : url;
  }
}

/** Stop the 3D view of a pair that is about to be replaced (it may be gone after an undo). */
function unloadViewer() {
  const iframe = $("#view3d-frame iframe");
  if (iframe && iframe.dataset.src) {
    iframe.dataset.src = "";
    iframe.src = "about:blank";
  }
}

function showProgress(weights) {
  state.weights = weights;
  const n = weights.n_answers;
  $("#n-answers").textContent = String(n);
  const c = weights.convergence;
  $("#convergence-value").textContent = fmtPct(c);
  const meter = $("#convergence-meter");
  meter.setAttribute("aria-valuenow", String(Math.round(100 * c)));
  meter.firstElementChild.style.width = `${Math.round(100 * c)}%`;
  weightsChart($("#weights-chart"), weights, `Learned weights after ${n} answers`);
}

async function postAnswer({ query_id, choice }) {
  const sid = encodeURIComponent(state.session.id);
  return api.post(`/api/sessions/${sid}/answers`, { query_id, choice }, {
    headers: { "X-Session-Token": state.session.token },
    keep: true,
    note: "Your answer is kept and will be sent when it is back.",
  });
}

async function answer(choice, source) {
  if (!state.query || state.finished) return;
  const now = performance.now();
  // A key bounced or pressed twice by accident: the same answer within a moment counts once.
  if (isDoublePress(state.lastPress, choice, now, source)) return;
  if (state.busy) {
    if (state.pending && state.pending.choice !== choice) notices.show("busy", "info", "Still saving your previous answer…", { timeoutMs: 2500 });
    return;
  }
  state.lastPress = { choice, at: now };
  state.busy = true;
  const pending = { query_id: state.query.query_id, choice };
  state.pending = pending;
  localStorage.setItem(store.pendingKey(state.session.id), JSON.stringify(pending));
  const button = document.querySelector(`.answer[data-choice="${choice}"]`);
  if (button) button.classList.add("chosen");
  setBusy(true);
  unloadViewer();
  try {
    const stored = await postAnswer(pending);
    localStorage.removeItem(store.pendingKey(state.session.id));
    state.pending = null;
    await refresh(stored.weights);
  } catch (err) {
    localStorage.removeItem(store.pendingKey(state.session.id));
    state.pending = null;
    if (button) button.classList.remove("chosen");
    notices.error(err.message);
    loadViewer();
  } finally {
    state.busy = false;
    setBusy(false);
  }
}

/** After an answer or an undo: the new progress, then the next pair (or the done state). */
async function refresh(weights) {
  showProgress(weights);
  if (isFinished(weights, state.session.target) && !state.keepGoing) {
    finish();
    return;
  }
  try {
    showQuery(await fetchQuery());
  } catch (err) {
    handleQueryError(err);
  }
}

async function undo() {
  if (state.busy || !state.session) return;
  state.busy = true;
  setBusy(true);
  unloadViewer();
  try {
    const undone = await api.del(`/api/sessions/${encodeURIComponent(state.session.id)}/answers/last`, {
      headers: { "X-Session-Token": state.session.token },
    });
    state.lastPress = { choice: null, at: 0 };
    if (state.finished) {
      state.finished = false;
      state.keepGoing = true;
      show("labelling");
    }
    await refresh(undone.weights);
    notices.show("undo", "info", "Your last answer was taken back; this is that pair again.", { timeoutMs: 3000 });
  } catch (err) {
    notices.error(err.message);
    loadViewer();
  } finally {
    state.busy = false;
    setBusy(false);
  }
}

function setBusy(on) {
  $("#labelling").setAttribute("aria-busy", on ? "true" : "false");
}

// ------------------------------------------------------------------ done
async function finish(reason) {
  state.finished = true;
  show("done");
  const s = state.session;
  const w = state.weights; // null when the session was over before any weights came
  const n = w ? w.n_answers : 0;
  const parts = [`${s.annotator}, you answered ${n} pair${n === 1 ? "" : "s"}`];
  if (w && w.convergence >= CONVERGED) parts.push(` and the belief has converged (${fmtPct(w.convergence)}).`);
  else parts.push(reason ? `. ${reason}` : `; the target of ${s.target} is reached (convergence ${fmtPct(w ? w.convergence : null)}).`);
  $("#done-text").textContent = parts.join("");
  $("#done-plan").href = `/plan?scene=${encodeURIComponent(s.scene_id)}&${s.mode}=${encodeURIComponent(s.id)}`;
  if (w) weightsChart($("#done-weights"), w, "Learned weights");
  $("#done-more").hidden = Boolean(reason);
  const layer = { session_id: s.id };
  const body = {
    scene_id: s.scene_id,
    [s.mode]: layer,
    context: s.mode === "concealment" ? { traversability: 0, concealment: 1 } : { traversability: 1, concealment: 0 },
  };
  if (s.adversary) body.adversary = s.adversary;
  try {
    const costmap = await api.post("/api/costmaps", body);
    const url = `/api/costmaps/${encodeURIComponent(costmap.id)}.png`;
    replace($("#done-costmap"), h("img", { src: url, alt: `The ${s.mode} costmap learned from your answers`, width: costmap.width, height: costmap.height }),
      costmapLegend());
    const link = $("#done-costmap-link");
    link.href = url;
    link.hidden = false;
  } catch (err) {
    replace($("#done-costmap"), h("p", { class: "notice error" }, err.message));
  }
}

// ------------------------------------------------------------------ keys and buttons
function onKey(event) {
  const help = $("#help");
  if (event.key === "Escape" && help.open) return; // the dialog closes itself
  if ($("#labelling").hidden && !(state.finished && (event.key === "z" || event.key === "Z"))) return;
  const target = event.target;
  if (target && (target.matches?.("input, select, textarea") || target.isContentEditable)) return;
  const action = keyAction(event);
  if (!action) return;
  if (help.open && action !== "help") return;
  event.preventDefault();
  if (event.repeat) return; // holding a key down is one press
  if (action === "help") toggleHelp();
  else if (action === "undo") undo();
  else if (action === "replay") replay();
  else answer(action, "key");
}

function toggleHelp() {
  const help = $("#help");
  if (help.open) help.close();
  else help.showModal();
}

function replay() {
  const details = $("#view3d");
  if (!details.open) details.open = true;
  loadViewer({ replay: true });
}

function wire() {
  document.addEventListener("keydown", onKey);
  // A click into the 3D view sends keys there; say how to get them back.
  window.addEventListener("blur", () => {
    setTimeout(() => {
      if (document.activeElement && document.activeElement.tagName === "IFRAME" && !$("#labelling").hidden) {
        notices.show("keys", "info", "The keys now go to the 3D view; click anywhere on the page to answer with the keys again.", { timeoutMs: 6000 });
      }
    }, 0);
  });
  window.addEventListener("focus", () => notices.clear("keys"));
  // Space on a focused button would also click it; the shortcut already handled it.
  document.addEventListener("keyup", (e) => { if (e.key === " " && !$("#labelling").hidden && e.target.matches?.("button")) e.preventDefault(); });
  document.querySelectorAll(".answer[data-choice]").forEach((b) => b.addEventListener("click", () => answer(b.dataset.choice, "click")));
  $("#undo-button").addEventListener("click", undo);
  $("#help-button").addEventListener("click", toggleHelp);
  $("#help-close").addEventListener("click", () => $("#help").close());
  $("#zoom-button").addEventListener("click", () => {
    state.zoomed = !state.zoomed;
    const b = $("#zoom-button");
    b.setAttribute("aria-pressed", String(state.zoomed));
    b.textContent = state.zoomed ? "Zoomed to the pair" : "Whole map";
    if (state.query) showQuery(state.query);
  });
  $("#done-more").addEventListener("click", async () => {
    state.keepGoing = true;
    state.finished = false;
    show("labelling");
    try {
      showQuery(await fetchQuery());
    } catch (err) {
      handleQueryError(err);
    }
  });
}

wire();
const params = new URLSearchParams(location.search);
if (params.get("session")) resume(params.get("session"), params.get("token"), Number(params.get("target")) || null);
else startForm();

