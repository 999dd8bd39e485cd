// The pages' readings of the API's records (frontend/js/records.js), on records shaped as the
// OpenAPI document describes them. Run by `make test` (node --test, no packages).

import assert from "node:assert/strict";
import { test } from "node:test";

import {
  agreement,
  answersCsv,
  densify,
  medianSeconds,
  queryConflict,
  readExport,
  annotatorModelRows,
  learnerText,
  sessionRow,
  weightBars,
} from "../../frontend/js/records.js";

const weights = (n, convergence, mean = { road: 0.8, water: -0.6 }) => ({
  mode: "traversability",
  features: ["road", "water"],
  mean,
  std: { road: 0.1, water: 0.2 },
  n_answers: n,
  convergence,
  centred: true,
  uninformed: [],
});

const SESSION = {
  id: "s1", scene_id: "sc1", annotator: "alice", mode: "traversability", features: ["road", "water"],
  start: [1.5, 2.5], goal: [30.5, 40.5], adversary: null, n_candidates: 3, requested: 3,
  acquisition: "mutual_information", seed: 0, status: "open", n_answers: 2, message: null,
  created_at: "2026-01-01T12:00:00Z", feature_kind: "thesis", feature_names: ["road", "water"],
  learner: {
    features: "thesis", acquisition: "mutual_information", batch: null, batch_size: 1,
    cover_groups: false, ratio_prior: false,
    user_model: { beta: 20, infer_beta: false, lapse: 0, equal_margin: 0.5, infer_margin: false, response_time: false },
  },
};

/** A SessionExport of three candidates and two answers (the second shown with B first). */
function exportOf(choices, responseMs = [4000, null], session = SESSION) {
  const ids = ["t0", "t1", "t2"];
  const points = { t0: [[1.5, 2.5], [2.5, 3.5]], t1: [[1.5, 2.5], [1.5, 3.5]], t2: [[1.5, 2.5], [2.5, 2.5]] };
  const pairs = [["t0", "t1"], ["t2", "t0"]];
  return {
    session,
    candidates: ids.map((id, index) => ({ trajectory_id: id, index, points: points[id], features: { road: 0.5, water: 0.5 } })),
    queries: pairs.map(([a, b], index) => ({
      query_id: `q${index}`, index, a, b, a_index: ids.indexOf(a), b_index: ids.indexOf(b),
      swapped: index === 1, created_at: "2026-01-01T12:00:00Z", shown_at: "2026-01-01T12:00:05Z",
    })),
    answers: choices.map((choice, index) => ({
      answer_id: `a${index}`, query_id: `q${index}`, index, choice, annotator: session.annotator,
      shown_at: "2026-01-01T12:00:05Z", answered_at: `2026-01-01T12:0${index + 1}:00Z`,
      response_ms: responseMs[index], weights: weights(index + 1, 0.3 + 0.2 * index),
    })),
    weights: weights(choices.length, 0.5),
  };
}

test("a session row takes the list item's own fields, times in seconds", () => {
  const item = { ...SESSION, convergence: 0.71, last_activity: "2026-01-01T12:09:41Z", median_response_ms: 4210 };
  const row = sessionRow(item, { sc1: { id: "sc1", name: "demo" } });
  assert.deepEqual(row, {
    id: "s1", annotator: "alice", scene: "demo", mode: "traversability", answers: 2,
    convergence: 0.71, last: Date.parse("2026-01-01T12:09:41Z"), median: 4.21, status: "open",
    learner: "thesis · mutual information",
  });
  const fresh = sessionRow({ ...item, convergence: null, median_response_ms: null }, {});
  assert.equal(fresh.convergence, null);
  assert.equal(fresh.median, null);
  assert.equal(fresh.scene, "Scene sc1");
});

test("an export is read by the trajectory ids its queries name", () => {
  const rec = readExport(exportOf(["a", "equal"]));
  assert.equal(rec.session.annotator, "alice");
  assert.deepEqual([...rec.candidates.keys()], ["t0", "t1", "t2"]);
  assert.deepEqual(rec.answers.map((a) => [a.index, a.query_id, a.choice, a.a_id, a.b_id, a.seconds]), [
    [1, "q0", "a", "t0", "t1", 4],
    [2, "q1", "equal", "t2", "t0", null],
  ]);
  assert.equal(rec.answers[1].answered, Date.parse("2026-01-01T12:02:00Z"));
  assert.deepEqual(rec.history.map((h) => [h.n, h.convergence]), [[1, 0.3], [2, 0.5]]);
  assert.equal(rec.weights.n_answers, 2);
  assert.equal(medianSeconds(rec), 4);
});

test("the answers CSV quotes what needs quoting and leaves unknown times empty", () => {
  const rec = readExport(exportOf(["a", "b"]));
  rec.answers[0].query_id = 'q"0,x';
  assert.equal(answersCsv(rec), [
    "index,query_id,choice,a_trajectory_id,b_trajectory_id,seconds,answered_at",
    '1,"q""0,x",a,t0,t1,4.000,2026-01-01T12:01:00.000Z',
    "2,q1,b,t2,t0,,2026-01-01T12:02:00.000Z",
    "",
  ].join("\n"));
});

test("agreement counts the shared pairs answered alike, whatever side each was shown on", () => {
  const first = readExport(exportOf(["a", "b"])); // t0 over t1; t0 over t2
  const same = readExport(exportOf(["a", "b"]));
  const other = readExport(exportOf(["b", "skip"])); // t1 over t0; the second pair skipped
  assert.deepEqual(agreement(first, same), { both: 2, same: 2, fraction: 1 });
  assert.deepEqual(agreement(first, other), { both: 1, same: 0, fraction: 0 });
  const none = readExport(exportOf([]));
  assert.deepEqual(agreement(first, none), { both: 0, same: 0, fraction: null });
});

test("weight bars follow the features' order and mark the groups no answer informs", () => {
  const w = { ...weights(3, 0.4), uninformed: ["water"] };
  assert.deepEqual(weightBars(w, (g) => g.toUpperCase()), {
    categories: ["ROAD", "WATER (n/a)"],
    values: [0.8, -0.6],
    errors: [0.1, 0.2],
  });
});

test("a 409 of the query says complete or busy by its status, and nothing else", () => {
  assert.equal(queryConflict({ detail: "…", status: "complete" }), "complete");
  assert.equal(queryConflict({ detail: "…", status: "busy" }), "busy");
  assert.equal(queryConflict({ detail: "Query 'x' is not the current query" }), null);
  assert.equal(queryConflict(null), null);
});

test("a drawn demonstration gets a point about every step, ends kept", () => {
  const path = densify([[0, 0], [3, 0], [3, 1]], 1);
  assert.deepEqual(path, [[0, 0], [1, 0], [2, 0], [3, 0], [3, 1]]);
  assert.deepEqual(densify([[0, 0], [1, 1]], 1), [[0, 0], [0.5, 0.5], [1, 1]]);
});

test("a learner in a few words: its features, acquisition and batches", () => {
  assert.equal(learnerText(SESSION.learner), "thesis · mutual information");
  const metres = { ...SESSION.learner, features: "metres", acquisition: "easy_information", batch: "medoids", batch_size: 3 };
  assert.equal(learnerText(metres), "metres · easy questions · medoids batches of 3");
  assert.equal(learnerText({ ...metres, acquisition: "something_new", batch: null }), "metres · something_new");
  assert.equal(learnerText(undefined), "—");
});

test("the annotator model rows say what was inferred and what was fixed", () => {
  const learner = {
    ...SESSION.learner, features: "metres", acquisition: "easy_information",
    user_model: { ...SESSION.learner.user_model, infer_beta: true, lapse: 0.1, equal_margin: 0.02, infer_margin: true },
  };
  const inferred = {
    ...weights(4, 0.5), feature_kind: "metres", learner, lapse: 0.1, uninformed_groups: ["tree_bush", "water"],
    beta: { mean: 23.46, std: 6.12, inferred: true }, equal_margin: { mean: 0.0214, std: 0.0071, inferred: true },
  };
  assert.deepEqual(annotatorModelRows(inferred), [
    { label: "Rationality (β)", value: "23.5 ± 6.1 (inferred)" },
    { label: "Lapse (random clicks)", value: "10 %" },
    { label: "“About equal” margin", value: "2.1 % ± 0.7 % (inferred)" },
    { label: "Groups not informed", value: "tree bush, water" },
    { label: "Learner", value: "metres · easy questions" },
  ]);
  const thesis = {
    ...weights(4, 0.5), feature_kind: "thesis", learner: SESSION.learner, lapse: 0, uninformed_groups: [],
    beta: { mean: 20, std: 0, inferred: false }, equal_margin: { mean: 0.5, std: 0, inferred: false },
  };
  const rows = Object.fromEntries(annotatorModelRows(thesis).map((r) => [r.label, r.value]));
  assert.equal(rows["Rationality (β)"], "20.0 (fixed)");
  assert.equal(rows["“About equal” margin"], "0.50 (fixed)");
  assert.equal(rows["Groups not informed"], "none");
  const noEqual = { ...thesis, learner: { ...SESSION.learner, user_model: { ...SESSION.learner.user_model, equal_margin: 0 } } };
  assert.equal(annotatorModelRows(noEqual)[2].value, "no “about equal”");
  // An answer's weights (no annotator model) give no rows.
  assert.equal(annotatorModelRows(weights(2, 0.3)), null);
});
