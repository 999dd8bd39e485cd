// The dashboard's readings of a study (frontend/js/study.js) on records shaped as the studies API
// sends them, and the label page's stop rule for a study's session. Run by `make test`.

import assert from "node:assert/strict";
import { test } from "node:test";

import { isFinished } from "../../frontend/js/labelling.js";
import {
  LOW_CONSISTENCY,
  LOW_RELIABILITY,
  MIN_SHARED,
  agreementMatrix,
  agreementWithOthers,
  annotatorRows,
  conditionProgress,
  curveSeries,
  flagReasons,
  inviteeNames,
  pooledBars,
  progressOf,
} from "../../frontend/js/study.js";

const WEIGHTS = {
  mode: "traversability",
  features: ["road", "water"],
  mean: { road: 0.9, water: -0.4 },
  std: { road: 0.1, water: 0.3 },
  n_annotators: 3,
  n_answers: 14,
  annotators: {
    ana: { session_id: "s1", mean: { road: 0.95, water: -0.3 }, reliability: 0.92 },
    ben: { session_id: "s2", mean: { road: 0.85, water: -0.5 }, reliability: 0.81 },
    cal: { session_id: "s3", mean: { road: -0.2, water: 0.9 }, reliability: 0.08 },
  },
};

const AGREEMENT = {
  krippendorff_alpha: 0.41,
  pairs: [
    { first: "ana", second: "ben", shared: 4, same: 4 },
    { first: "ana", second: "cal", shared: 4, same: 1 },
    { first: "ben", second: "cal", shared: 2, same: 0 },
  ],
  consistency: { ana: 1, ben: 0.5, cal: 0 },
};

const SESSIONS = new Map([["s1", { n_answers: 6 }], ["s2", { n_answers: 5 }], ["s3", { n_answers: 3 }]]);
const CONDITION_OF = new Map([["ana", "mi"], ["ben", "random"], ["cal", "mi"]]);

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
  const m = agreementMatrix(AGREEMENT.pairs, ["ana", "ben", "cal", "dee"]);
  assert.equal(m[0][0], null);
  assert.deepEqual(m[0][1], { shared: 4, same: 4, fraction: 1 });
  assert.deepEqual(m[1][0], m[0][1]);
  assert.deepEqual(m[2][0], { shared: 4, same: 1, fraction: 0.25 });
  assert.deepEqual(m[3][0], { shared: 0, same: 0, fraction: null });
  assert.deepEqual(agreementMatrix([{ first: "a", second: "b", shared: 0, same: 0 }], ["a", "b"])[0][1], { shared: 0, same: 0, fraction: null });
});

test("each annotator's agreement with the others sums their shared pairs", () => {
  const w = agreementWithOthers(AGREEMENT.pairs, ["ana", "ben", "cal"]);
  assert.deepEqual(w.get("ana"), { shared: 8, same: 5, fraction: 5 / 8 });
  assert.deepEqual(w.get("cal"), { shared: 6, same: 1, fraction: 1 / 6 });
});

test("an annotator is flagged with the reason in words, and only below the thresholds", () => {
  assert.deepEqual(flagReasons({ reliability: 0.9, consistency: 1, agreement: { shared: 8, same: 7, fraction: 7 / 8 } }), []);
  const low = flagReasons({ reliability: 0.08, consistency: 0, agreement: { shared: 6, same: 1, fraction: 1 / 6 } });
  assert.equal(low.length, 3);
  assert.match(low[0], /^Low reliability \(8%\)/);
  assert.match(low[1], /only 0% of the repeated pairs/);
  assert.match(low[2], /on 1 of 6 shared pairs \(17%\)/);
  // At the thresholds nobody is flagged; unknown values (nothing repeated yet) flag nothing.
  assert.deepEqual(flagReasons({ reliability: LOW_RELIABILITY, consistency: LOW_CONSISTENCY }), []);
  assert.deepEqual(flagReasons({ reliability: null, consistency: null }), []);
  // Too few shared pairs say nothing about agreement.
  assert.deepEqual(flagReasons({ reliability: 1, consistency: 1, agreement: { shared: MIN_SHARED - 1, same: 0, fraction: 0 } }), []);
});

test("annotator rows join the pooled model, the agreement and the sessions", () => {
  const rows = annotatorRows(WEIGHTS, AGREEMENT, SESSIONS, CONDITION_OF, 5);
  assert.deepEqual(rows.map((r) => [r.annotator, r.condition, r.answers, r.progress.fraction, r.reliability, r.consistency]), [
    ["ana", "mi", 6, 1, 0.92, 1],
    ["ben", "random", 5, 1, 0.81, 0.5],
    ["cal", "mi", 3, 0.6, 0.08, 0],
  ]);
  assert.deepEqual(rows.map((r) => r.reasons.length > 0), [false, false, true]);
  // Before anyone repeated a pair (or without the agreement at all) consistency is unknown.
  const bare = annotatorRows(WEIGHTS, null, {}, {}, 5);
  assert.deepEqual(bare.map((r) => [r.answers, r.condition, r.consistency, r.agreement]), [[0, null, null, null], [0, null, null, null], [0, null, null, null]]);
});

test("progress per condition counts each annotator up to the target", () => {
  const rows = annotatorRows(WEIGHTS, AGREEMENT, SESSIONS, CONDITION_OF, 5);
  const got = conditionProgress(rows, [{ name: "mi" }, { name: "random" }, { name: "empty" }], 5);
  assert.deepEqual(got, [
    { name: "mi", annotators: 2, answers: 9, progress: { done: 8, target: 10, fraction: 0.8 } },
    { name: "random", annotators: 1, answers: 5, progress: { done: 5, target: 5, fraction: 1 } },
    { name: "empty", annotators: 0, answers: 0, progress: { done: 0, target: 0, fraction: null } },
  ]);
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

test("pooled bars keep the record's group order", () => {
  assert.deepEqual(pooledBars(WEIGHTS), { categories: ["road", "water"], values: [0.9, -0.4], errors: [0.1, 0.3] });
});

test("a study's session stops at its target, not when its own belief converges", () => {
  assert.equal(isFinished({ n_answers: 4, convergence: 0.99 }, 30, { untilTarget: true }), false);
  assert.equal(isFinished({ n_answers: 30, convergence: 0.2 }, 30, { untilTarget: true }), true);
  assert.equal(isFinished({ n_answers: 4, convergence: 0.99 }, 30), true);
});
