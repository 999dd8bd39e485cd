// The dashboard's readings of a study (frontend/js/study.js) on records shaped as the studies API
// sends them, and the label page's stop rule for a study's session. Run by `make test`.

import assert from "node:assert/strict";
import { test } from "node:test";

import { isFinished } from "../../frontend/js/labelling.js";
import {
  LOW_CONSISTENCY,
  LOW_RELIABILITY,
  agreementMatrix,
  agreementWithOthers,
  annotatorRows,
  conditionProgress,
  curveDomain,
  curveSeries,
  flagReasons,
  inviteeNames,
  pooledBars,
  progressOf,
  studyProgress,
} from "../../frontend/js/study.js";

const WEIGHTS = {
  mode: "traversability",
  features: ["road", "water"],
  mean: { road: 0.9, water: -0.4 },
  std: { road: 0.1, water: 0.3 },
  n_annotators: 3,
  n_answers: 13,
  uninformed: [],
  annotators: {
    ana: { session_id: "s1", condition: "mi", n_answers: 6, mean: { road: 0.95, water: -0.3 }, reliability: 0.92, rationality: 9.1, lapse: 0.02 },
    ben: { session_id: "s2", condition: "random", n_answers: 4, mean: { road: 0.85, water: -0.5 }, reliability: 0.81, rationality: 6.3, lapse: 0.05 },
    cal: { session_id: "s3", condition: "mi", n_answers: 3, mean: { road: -0.2, water: 0.9 }, reliability: 0.08, rationality: 0.4, lapse: 0.7 },
  },
};

const AGREEMENT = {
  krippendorff_alpha: 0.41,
  n_units: 5,
  pairs: [
    { a: "ana", b: "ben", n_shared: 4, agreement: 1 },
    { a: "ana", b: "cal", n_shared: 4, agreement: 0.25 },
    { a: "ben", b: "cal", n_shared: 2, agreement: 0 },
    { a: "ana", b: "dee", n_shared: 0, agreement: null },
  ],
  consistency: { ana: 1, ben: 0.75, cal: 0, dee: null },
};

const progress = (annotator, session_id, condition, n_answers) => ({ annotator, session_id, condition, n_answers, target_answers: 5, complete: n_answers >= 5 });

/** A StudyView of two conditions: four annotators, one of them without an answer yet. */
const STUDY = {
  id: "st1", name: "hill crossing", target_answers: 5, n_annotators: 4, n_answers: 14,
  conditions: [
    { name: "mi", acquisition: "mutual_information", n_annotators: 2, n_answers: 9 },
    { name: "random", acquisition: "random", n_annotators: 2, n_answers: 5 },
  ],
  progress: [progress("ana", "s1", "mi", 6), progress("ben", "s2", "random", 5), progress("cal", "s3", "mi", 3), progress("dee", "s4", "random", 0)],
};

test("invited names: one per line or comma, trimmed, blank ones dropped, each once", () => {
  assert.deepEqual(inviteeNames(" Ana Lima \n\nBen, cal ;  Ana lima\n ben  "), { names: ["Ana Lima", "Ben", "cal"], repeated: ["Ana lima", "ben"] });
  assert.deepEqual(inviteeNames("  \n , "), { names: [], repeated: [] });
  assert.deepEqual(inviteeNames("Dana   Ruiz"), { names: ["Dana Ruiz"], repeated: [] });
});

test("progress is capped at the target and has no fraction without one", () => {
  assert.deepEqual(progressOf(12, 30), { done: 12, target: 30, fraction: 0.4 });
  assert.equal(progressOf(32, 30).fraction, 1);
  assert.equal(progressOf(0, 0).fraction, null);
});

test("the agreement matrix is symmetric, empty on the diagonal, and says when nothing was shared", () => {
  const m = agreementMatrix(AGREEMENT.pairs, ["ana", "ben", "cal", "dee", "eve"]);
  assert.equal(m[0][0], null);
  assert.deepEqual(m[0][1], { shared: 4, same: 4, fraction: 1 });
  assert.deepEqual(m[1][0], m[0][1]);
  assert.deepEqual(m[2][0], { shared: 4, same: 1, fraction: 0.25 });
  assert.deepEqual(m[3][0], { shared: 0, same: 0, fraction: null });
  assert.deepEqual(m[4][0], { shared: 0, same: 0, fraction: null });
});

test("each annotator's agreement with the others sums their shared pairs", () => {
  const w = agreementWithOthers(AGREEMENT.pairs, ["ana", "ben", "cal", "dee"]);
  assert.deepEqual(w.get("ana"), { shared: 8, same: 5, fraction: 5 / 8 });
  assert.deepEqual(w.get("cal"), { shared: 6, same: 1, fraction: 1 / 6 });
  assert.deepEqual(w.get("dee"), { shared: 0, same: 0, fraction: null });
});

test("an annotator is flagged with the reason in words, and only below the thresholds", () => {
  assert.deepEqual(flagReasons({ reliability: 0.9, consistency: 1 }), []);
  const low = flagReasons({ reliability: 0.08, consistency: 0 });
  assert.equal(low.length, 2);
  assert.match(low[0], /^Low reliability \(8%\)/);
  assert.match(low[1], /only 0% of the repeated pairs/);
  // Disagreeing with the others is no flag of its own (they may be the careless ones).
  assert.deepEqual(flagReasons({ reliability: 0.9, consistency: 1, agreement: { shared: 6, same: 1, fraction: 1 / 6 } }), []);
  // One of two repeats answered differently is flagged; at the thresholds nobody is; unknown
  // values (nothing repeated yet) flag nothing.
  assert.equal(flagReasons({ reliability: 0.9, consistency: 0.5 }).length, 1);
  assert.deepEqual(flagReasons({ reliability: LOW_RELIABILITY, consistency: LOW_CONSISTENCY }), []);
  assert.deepEqual(flagReasons({ reliability: null, consistency: null }), []);
});

test("annotator rows join the study's progress, the pooled model and the agreement", () => {
  const rows = annotatorRows(STUDY, WEIGHTS, AGREEMENT);
  assert.deepEqual(rows.map((r) => [r.annotator, r.condition, r.answers, r.progress.fraction, r.complete, r.reliability, r.consistency]), [
    ["ana", "mi", 6, 1, true, 0.92, 1],
    ["ben", "random", 5, 1, true, 0.81, 0.75],
    ["cal", "mi", 3, 0.6, false, 0.08, 0],
    // Invited, nothing answered: in the table, but nothing to judge yet.
    ["dee", "random", 0, 0, false, null, null],
  ]);
  assert.deepEqual(rows.map((r) => r.reasons.length > 0), [false, false, true, false]);
  // Without the pooled model and agreement (not read yet) nobody is flagged.
  const bare = annotatorRows(STUDY, null, null);
  assert.deepEqual(bare.map((r) => [r.reliability, r.consistency, r.agreement, r.reasons]), STUDY.progress.map(() => [null, null, null, []]));
});

test("progress per condition counts each annotator up to the target", () => {
  const rows = annotatorRows(STUDY, WEIGHTS, AGREEMENT);
  const got = conditionProgress(rows, [...STUDY.conditions, { name: "empty", acquisition: "random", n_annotators: 0, n_answers: 0 }], 5);
  assert.deepEqual(got, [
    { name: "mi", annotators: 2, answers: 9, progress: { done: 8, target: 10, fraction: 0.8 } },
    { name: "random", annotators: 2, answers: 5, progress: { done: 5, target: 10, fraction: 0.5 } },
    { name: "empty", annotators: 0, answers: 0, progress: { done: 0, target: 0, fraction: null } },
  ]);
});

test("a study's progress counts every annotator up to the target, an unanswered one too", () => {
  assert.deepEqual(studyProgress(STUDY), { done: 5 + 5 + 3 + 0, target: 20, fraction: 13 / 20 });
  assert.equal(studyProgress({ ...STUDY, progress: [] }).fraction, null);
});

test("a curve of the pooled model becomes one line per group with its spread", () => {
  const curve = [
    { n_answers: 1, mean: { road: 0.2, water: 0.1 }, std: { road: 0.5, water: 0.6 } },
    { n_answers: 2, mean: { road: 0.6, water: -0.2 }, std: { road: 0.3, water: 0.4 } },
  ];
  assert.deepEqual(curveSeries(curve, ["road", "water"], (g) => g.toUpperCase()), {
    x: [1, 2],
    series: [
      { name: "ROAD", values: [0.2, 0.6], spread: [0.5, 0.3] },
      { name: "WATER", values: [0.1, -0.2], spread: [0.6, 0.4] },
    ],
  });
});

test("every condition's learning curve shares one range that fills its chart", () => {
  const conditions = {
    mi: [{ n_answers: 5, mean: { road: -0.42, water: -0.2 }, std: { road: 0.05, water: 0.02 } }],
    random: [{ n_answers: 5, mean: { road: -0.5, water: -0.3 }, std: { road: 0.1, water: null } }],
  };
  // -0.6 (road's mean less its spread) to 0, widened by a tenth and rounded out to tenths.
  assert.deepEqual(curveDomain(conditions, ["road", "water"]), [-0.7, 0.1]);
  // Never past what unit weights can reach.
  assert.deepEqual(curveDomain({ mi: [{ mean: { road: 0.9, water: -0.95 }, std: { road: 0.2, water: 0.2 } }] }, ["road", "water"]), [-1, 1]);
});

test("pooled bars keep the record's group order", () => {
  assert.deepEqual(pooledBars(WEIGHTS), { categories: ["road", "water"], values: [0.9, -0.4], errors: [0.1, 0.3] });
});

test("a study's session stops at its target, not when its own belief converges", () => {
  assert.equal(isFinished({ n_answers: 4, convergence: 0.99 }, 30, { untilTarget: true }), false);
  assert.equal(isFinished({ n_answers: 30, convergence: 0.2 }, 30, { untilTarget: true }), true);
  assert.equal(isFinished({ n_answers: 4, convergence: 0.99 }, 30), true);
});
