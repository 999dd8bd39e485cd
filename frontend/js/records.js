// The API's records as the pages use them: pure functions of what the server sends.
//
// Every field read here is a field of the OpenAPI document (/openapi.json), under the name it
// has there; the pages ship with the server, so there is no other spelling to try. No DOM:
// `node --test tests/js/` runs these (make test).

import { median, toMillis } from "./dom.js";

/**
 * One row of the sessions table from a `SessionListItem` (GET /api/sessions).
 * @returns {{id: string, annotator: string, scene: string, mode: string, answers: number,
 *   convergence: number|null, last: number|null, median: number|null, status: string,
 *   learner: string}}
 */
export function sessionRow(s, scenesById = {}) {
  const scene = scenesById[s.scene_id];
  return {
    id: s.id,
    annotator: s.annotator,
    scene: scene ? scene.name : `Scene ${s.scene_id}`,
    mode: s.mode,
    answers: s.n_answers,
    convergence: s.convergence,
    last: toMillis(s.last_activity),
    median: s.median_response_ms === null ? null : s.median_response_ms / 1000,
    status: s.status,
    learner: learnerText(s.learner),
  };
}

const ACQUISITION_TEXT = {
  easy_information: "easy questions",
  mutual_information: "mutual information",
  volume_removal: "volume removal",
  disagreement: "disagreement",
  regret: "regret",
  thompson: "Thompson",
  random: "random pairs",
};

/**
 * A session's learner (`LearnerPublic`) in a few words: features, acquisition, batches,
 * e.g. "metres · easy questions" or "thesis · mutual information · medoids batches of 3".
 * @returns {string}
 */
export function learnerText(learner) {
  if (!learner) return "—";
  const parts = [learner.features, ACQUISITION_TEXT[learner.acquisition] || learner.acquisition];
  if (learner.batch) parts.push(`${learner.batch} batches of ${learner.batch_size}`);
  return parts.join(" · ");
}

const estimate = (e, digits, scale = 1, unit = "") => {
  const mean = `${(scale * e.mean).toFixed(digits)}${unit}`;
  return e.inferred ? `${mean} ± ${(scale * e.std).toFixed(digits)}${unit} (inferred)` : `${mean} (fixed)`;
};

/**
 * What the belief learned about the annotator, from `SessionWeightsPublic` (GET
 * /api/sessions/{id}/weights), as labelled rows for the dashboard: rationality, lapse, the
 * "about equal" margin (a relative difference with metres features), the groups no
 * candidate could inform and the learner. Null for a weights record without them.
 * @returns {Array<{label: string, value: string}>|null}
 */
export function annotatorModelRows(weights) {
  if (!weights || !weights.beta || !weights.learner) return null;
  const metres = weights.feature_kind === "metres";
  const margin = weights.learner.user_model.equal_margin === 0 && !weights.equal_margin.inferred
    ? "no “about equal”"
    : metres ? estimate(weights.equal_margin, 1, 100, " %") : estimate(weights.equal_margin, 2);
  return [
    { label: "Rationality (β)", value: estimate(weights.beta, 1) },
    { label: "Lapse (random clicks)", value: `${(100 * weights.lapse).toFixed(0)} %` },
    { label: "“About equal” margin", value: margin },
    {
      label: "Groups not informed",
      value: weights.uninformed_groups.length ? weights.uninformed_groups.map((g) => g.replace(/_/g, " ")).join(", ") : "none",
    },
    { label: "Learner", value: learnerText(weights.learner) },
  ];
}

/**
 * The parts of a `SessionExport` (GET /api/sessions/{id}/export) the pages use:
 * {session, candidates: Map trajectory id -> points, answers: [{index, query_id, choice, a_id,
 *  b_id, seconds, answered}], history: [{n, mean, std, centred, convergence}], weights}.
 */
export function readExport(ex) {
  const candidates = new Map(ex.candidates.map((c) => [c.trajectory_id, c.points]));
  const queries = new Map(ex.queries.map((q) => [q.query_id, q]));
  const answers = ex.answers.map((a, i) => {
    const q = queries.get(a.query_id);
    return {
      index: i + 1,
      query_id: a.query_id,
      choice: a.choice,
      a_id: q ? q.a : null,
      b_id: q ? q.b : null,
      seconds: a.response_ms === null ? null : a.response_ms / 1000,
      answered: toMillis(a.answered_at),
    };
  });
  // The weights right after each answer ride on the answers.
  const history = ex.answers.map((a) => ({
    n: a.weights.n_answers,
    mean: a.weights.mean,
    std: a.weights.std,
    centred: a.weights.centred,
    convergence: a.weights.convergence,
  }));
  return { session: ex.session, candidates, answers, history, weights: ex.weights };
}

/** The session's answers as CSV text (one line each, with the trajectories shown). */
export function answersCsv(rec) {
  const esc = (v) => (v === null || v === undefined ? "" : /[",\n]/.test(String(v)) ? `"${String(v).replace(/"/g, '""')}"` : String(v));
  const lines = [["index", "query_id", "choice", "a_trajectory_id", "b_trajectory_id", "seconds", "answered_at"].join(",")];
  for (const a of rec.answers) {
    lines.push([a.index, a.query_id, a.choice, a.a_id, a.b_id, a.seconds === null ? "" : a.seconds.toFixed(3), a.answered === null ? "" : new Date(a.answered).toISOString()].map(esc).join(","));
  }
  return `${lines.join("\n")}\n`;
}

/** The median time to answer, in seconds, of a read export's answers (null without any). */
export function medianSeconds(rec) {
  return median(rec.answers.map((a) => a.seconds));
}

/** Key of a trajectory by its geometry, so that pairs of different sessions can be matched. */
export function trajectoryKey(points) {
  return (points || []).map(([x, y]) => `${x.toFixed(1)},${y.toFixed(1)}`).join(";");
}

/**
 * Agreement of two read exports on the pairs both answered (neither skipped): the fraction where
 * they preferred the same trajectory (or both said about equal).
 * @returns {{both: number, same: number, fraction: number|null}}
 */
export function agreement(recA, recB) {
  const prefs = (rec) => {
    const out = new Map();
    for (const a of rec.answers) {
      if (a.choice === "skip") continue;
      const ka = trajectoryKey(rec.candidates.get(a.a_id));
      const kb = trajectoryKey(rec.candidates.get(a.b_id));
      if (!ka || !kb) continue;
      const pair = ka < kb ? `${ka}|${kb}` : `${kb}|${ka}`;
      out.set(pair, a.choice === "equal" ? "equal" : a.choice === "a" ? ka : kb);
    }
    return out;
  };
  const pa = prefs(recA);
  const pb = prefs(recB);
  let both = 0;
  let same = 0;
  for (const [pair, pref] of pa) {
    if (!pb.has(pair)) continue;
    both += 1;
    if (pb.get(pair) === pref) same += 1;
  }
  return { both, same, fraction: both ? same / both : null };
}

/**
 * The bars of a `WeightsPublic` record: one category per feature, in the record's order; groups no
 * answer can inform are marked "(n/a)", so nobody reads meaning into their bars.
 * @param {(name: string) => string} label how a group's name is shown
 */
export function weightBars(weights, label = (g) => g) {
  const uninformed = new Set(weights.uninformed);
  return {
    categories: weights.features.map((f) => (uninformed.has(f) ? `${label(f)} (n/a)` : label(f))),
    values: weights.features.map((f) => weights.mean[f]),
    errors: weights.features.map((f) => weights.std[f]),
  };
}

/**
 * What a 409 of GET /api/sessions/{id}/query means, from its body's `status`: "complete" (every
 * pair has been asked: stop) or "busy" (other writers: ask again shortly). Another 409 is neither.
 * @returns {"complete"|"busy"|null}
 */
export function queryConflict(body) {
  const status = body ? body.status : null;
  return status === "complete" || status === "busy" ? status : null;
}

/** Waypoints -> a path with a point about every `step` metres, as a driven demonstration would be. */
export function densify(points, step) {
  const round = (v) => Math.round(v * 1000) / 1000;
  const out = [points[0]];
  for (let i = 1; i < points.length; i += 1) {
    const [x0, y0] = points[i - 1];
    const [x1, y1] = points[i];
    const n = Math.max(1, Math.ceil(Math.hypot(x1 - x0, y1 - y0) / step));
    for (let k = 1; k <= n; k += 1) out.push([round(x0 + ((x1 - x0) * k) / n), round(y0 + ((y1 - y0) * k) / n)]);
  }
  return out;
}
