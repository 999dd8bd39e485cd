// A study's records as the dashboard shows them: pure functions of what the studies API sends.
//
// Every field read here is a field of the OpenAPI document (/openapi.json) under the name it has
// there. No DOM: `node --test tests/js/` runs these (make test).

/** Below this reliability the pooled model barely counts an annotator: the dashboard says so. */
export const LOW_RELIABILITY = 0.5;
/**
 * Below this share of repeated pairs answered the same way, an annotator is flagged: a careful
 * one repeats most answers, while one clicking A or B at random repeats half of them (a third
 * when "about equal" is among the clicks). With two repeats, one answer changed is flagged.
 */
export const LOW_CONSISTENCY = 0.6;

/**
 * The names typed into the invitation box: one per line or separated by commas, trimmed, empty
 * ones dropped, each once (in the order typed).
 * @returns {{names: string[], repeated: string[]}}
 */
export function inviteeNames(text) {
  const names = [];
  const repeated = [];
  const seen = new Set();
  for (const raw of String(text || "").split(/[\n,;]/)) {
    const name = raw.trim().replace(/\s+/g, " ");
    if (!name) continue;
    const key = name.toLowerCase();
    if (seen.has(key)) {
      if (!repeated.includes(name)) repeated.push(name);
      continue;
    }
    seen.add(key);
    names.push(name);
  }
  return { names, repeated };
}

/** "12 of 30" and the fraction, capped at 1 (null when there is no target). */
export function progressOf(done, target) {
  return { done, target, fraction: target > 0 ? Math.min(1, done / target) : null };
}

/** How far a whole study is (a `StudyView`): each annotator counted up to the study's target. */
export function studyProgress(study) {
  const t = study.target_answers;
  return progressOf(study.progress.reduce((n, p) => n + Math.min(p.n_answers, t), 0), study.progress.length * t);
}

/**
 * The agreement matrix of a study's `pairs` (GET /api/studies/{id}/agreement: `{a, b, n_shared,
 * agreement}` each): one row and one column per annotator, in `names` order; a cell is
 * `{shared, same, fraction}`, or null on the diagonal. Annotators who shared no pair get
 * `{shared: 0, same: 0, fraction: null}`.
 */
export function agreementMatrix(pairs, names) {
  const byPair = new Map();
  for (const p of pairs) {
    byPair.set(`${p.a}\u0000${p.b}`, p);
    byPair.set(`${p.b}\u0000${p.a}`, p);
  }
  return names.map((a) => names.map((b) => {
    if (a === b) return null;
    const p = byPair.get(`${a}\u0000${b}`);
    return p ? cell(p) : { shared: 0, same: 0, fraction: null };
  }));
}

function cell(p) {
  const fraction = p.n_shared ? p.agreement : null;
  return { shared: p.n_shared, same: fraction === null ? 0 : Math.round(fraction * p.n_shared), fraction };
}

/**
 * Each annotator's agreement with everyone else pooled: shared pairs and pairs answered alike,
 * summed over the others. @returns {Map<string, {shared: number, same: number, fraction: number|null}>}
 */
export function agreementWithOthers(pairs, names) {
  const out = new Map(names.map((n) => [n, { shared: 0, same: 0, fraction: null }]));
  for (const p of pairs) {
    const c = cell(p);
    for (const who of [p.a, p.b]) {
      const o = out.get(who);
      if (!o) continue;
      o.shared += c.shared;
      o.same += c.same;
    }
  }
  for (const o of out.values()) o.fraction = o.shared ? o.same / o.shared : null;
  return out;
}

const pct = (f) => `${Math.round(100 * f)}%`;

/**
 * Why an annotator looks unreliable, in words: one sentence per reason (none: not flagged).
 * Disagreeing with the others is not a reason of its own: the others may be the careless ones,
 * and the pooled model's reliability already weighs each annotator against the consensus.
 * @param {{reliability: number|null, consistency: number|null}} a
 */
export function flagReasons(a, { minReliability = LOW_RELIABILITY, minConsistency = LOW_CONSISTENCY } = {}) {
  const reasons = [];
  if (a.reliability !== null && a.reliability !== undefined && a.reliability < minReliability) {
    reasons.push(`Low reliability (${pct(a.reliability)}): the answers fit the others' consensus little better than chance, so the pooled model barely counts them.`);
  }
  if (a.consistency !== null && a.consistency !== undefined && a.consistency < minConsistency) {
    reasons.push(`Inconsistent: only ${pct(a.consistency)} of the repeated pairs got the same answer the second time.`);
  }
  return reasons;
}

/**
 * One row per annotator of a study, in the order they were invited, for the progress and
 * quality tables: the study's `progress` (GET /api/studies/{id}) joined with the pooled model's
 * reliability (GET .../weights; null before the annotator gave an informative answer) and the
 * agreement's consistency and pairs (GET .../agreement).
 */
export function annotatorRows(study, weights, agreement) {
  const names = study.progress.map((p) => p.annotator);
  const withOthers = agreement ? agreementWithOthers(agreement.pairs, names) : new Map();
  return study.progress.map((p) => {
    const pooled = weights ? weights.annotators[p.annotator] : undefined;
    const row = {
      annotator: p.annotator,
      session_id: p.session_id,
      condition: p.condition,
      answers: p.n_answers,
      complete: p.complete,
      progress: progressOf(p.n_answers, p.target_answers),
      reliability: pooled ? pooled.reliability : null,
      consistency: agreement ? (agreement.consistency[p.annotator] ?? null) : null,
      agreement: withOthers.get(p.annotator) || null,
    };
    row.reasons = flagReasons(row);
    return row;
  });
}

/**
 * Progress per condition of a study's `conditions` (`{name, n_annotators, n_answers}`): the share
 * of its target reached, each annotator counted up to `target` answers.
 */
export function conditionProgress(rows, conditions, target) {
  return conditions.map((c) => {
    const done = rows.filter((r) => r.condition === c.name).reduce((n, r) => n + Math.min(r.answers, target), 0);
    return { name: c.name, annotators: c.n_annotators, answers: c.n_answers, progress: progressOf(done, c.n_annotators * target) };
  });
}

/**
 * The pooled model's weights over answers as line-chart series: one series per group with its
 * spread, over the curve's answer counts. `curve` is a list of `{n_answers, mean, std}`.
 */
export function curveSeries(curve, features, label = (g) => g) {
  return {
    x: curve.map((p) => p.n_answers),
    series: features.map((f) => ({ name: label(f), values: curve.map((p) => p.mean[f] ?? null), spread: curve.map((p) => p.std[f] ?? null) })),
  };
}

/**
 * One value range for every condition's learning curve, so that they read alike and fill their
 * charts: the curves' mean ± spread over all conditions and zero, widened by a tenth and
 * rounded out to tenths, within the unit weights' [-1, 1]. `conditions` maps each condition to
 * its curve (a list of `{mean, std}`).
 */
export function curveDomain(conditions, features) {
  let lo = 0;
  let hi = 0;
  for (const points of Object.values(conditions)) {
    for (const p of points) {
      for (const f of features) {
        const m = p.mean[f];
        if (m === null || m === undefined || Number.isNaN(m)) continue;
        const sd = p.std?.[f] || 0;
        lo = Math.min(lo, m - sd);
        hi = Math.max(hi, m + sd);
      }
    }
  }
  const pad = 0.1 * (hi - lo || 1);
  return [Math.max(-1, Math.floor(10 * (lo - pad)) / 10), Math.min(1, Math.ceil(10 * (hi + pad)) / 10)];
}

/** The bars of pooled weights (mean ± std per group, in the record's feature order). */
export function pooledBars(weights, label = (g) => g) {
  return {
    categories: weights.features.map(label),
    values: weights.features.map((f) => weights.mean[f]),
    errors: weights.features.map((f) => weights.std[f]),
  };
}
