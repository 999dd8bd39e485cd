// A study's records as the dashboard shows them: pure functions of what the studies API sends.
//
// Every field read here is a field of the OpenAPI document (/openapi.json) under the name it has
// there. No DOM: `node --test tests/js/` runs these (make test).

/** Below this reliability the pooled model barely counts an annotator: the dashboard says so. */
export const LOW_RELIABILITY = 0.5;
/**
 * Below this share of repeated pairs answered the same way, an annotator is flagged. Someone
 * answering at random among "A", "B" and "about equal" repeats an answer a third of the time.
 */
export const LOW_CONSISTENCY = 0.5;
/** Below this agreement with the others (on enough shared pairs), an annotator is flagged. */
export const LOW_AGREEMENT = 0.5;
/** Shared pairs needed before an agreement says anything about an annotator. */
export const MIN_SHARED = 3;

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

/**
 * The agreement matrix of a study's `pairs` (GET /api/studies/{id}/agreement): one row and one
 * column per annotator, in `names` order; a cell is `{shared, same, fraction}` or null on the
 * diagonal. Annotators who shared no pair get `{shared: 0, same: 0, fraction: null}`.
 */
export function agreementMatrix(pairs, names) {
  const byPair = new Map();
  for (const p of pairs) {
    byPair.set(`${p.first}\u0000${p.second}`, p);
    byPair.set(`${p.second}\u0000${p.first}`, p);
  }
  return names.map((a) => names.map((b) => {
    if (a === b) return null;
    const p = byPair.get(`${a}\u0000${b}`);
    if (!p) return { shared: 0, same: 0, fraction: null };
    return { shared: p.shared, same: p.same, fraction: p.shared ? p.same / p.shared : null };
  }));
}

/**
 * Each annotator's agreement with everyone else pooled: shared pairs and pairs answered alike,
 * summed over the others. @returns {Map<string, {shared: number, same: number, fraction: number|null}>}
 */
export function agreementWithOthers(pairs, names) {
  const out = new Map(names.map((n) => [n, { shared: 0, same: 0, fraction: null }]));
  for (const p of pairs) {
    for (const who of [p.first, p.second]) {
      const o = out.get(who);
      if (!o) continue;
      o.shared += p.shared;
      o.same += p.same;
    }
  }
  for (const o of out.values()) o.fraction = o.shared ? o.same / o.shared : null;
  return out;
}

const pct = (f) => `${Math.round(100 * f)}%`;

/**
 * Why an annotator looks unreliable, in words: one sentence per reason (none: not flagged).
 * @param {{reliability: number|null, consistency: number|null, repeats?: number,
 *          agreement?: {shared: number, same: number, fraction: number|null}}} a
 */
export function flagReasons(a, { minReliability = LOW_RELIABILITY, minConsistency = LOW_CONSISTENCY, minAgreement = LOW_AGREEMENT } = {}) {
  const reasons = [];
  if (a.reliability !== null && a.reliability !== undefined && a.reliability < minReliability) {
    reasons.push(`Low reliability (${pct(a.reliability)}): the answers fit the others' consensus little better than chance, so the pooled model barely counts them.`);
  }
  if (a.consistency !== null && a.consistency !== undefined && a.consistency < minConsistency) {
    reasons.push(`Inconsistent: only ${pct(a.consistency)} of the repeated pairs got the same answer the second time.`);
  }
  const ag = a.agreement;
  if (ag && ag.shared >= MIN_SHARED && ag.fraction !== null && ag.fraction < minAgreement) {
    reasons.push(`Disagrees with the others: the same answer on ${ag.same} of ${ag.shared} shared pairs (${pct(ag.fraction)}).`);
  }
  return reasons;
}

/**
 * One row per annotator of a study, for the progress and quality tables.
 * @param {object} weights GET /api/studies/{id}/weights
 * @param {object|null} agreement GET /api/studies/{id}/agreement
 * @param {Map<string, object>|object} sessions session id -> session summary (n_answers, ...)
 * @param {Map<string, string>|object} conditionOf annotator -> condition name
 * @param {number} target answers each annotator is asked for
 */
export function annotatorRows(weights, agreement, sessions, conditionOf, target) {
  const get = (m, k) => (m instanceof Map ? m.get(k) : m[k]);
  const names = Object.keys(weights.annotators);
  const withOthers = agreement ? agreementWithOthers(agreement.pairs, names) : new Map();
  return names.map((name) => {
    const a = weights.annotators[name];
    const s = get(sessions, a.session_id);
    const answers = s ? s.n_answers : 0;
    const consistency = agreement ? (agreement.consistency[name] ?? null) : null;
    const row = {
      annotator: name,
      session_id: a.session_id,
      condition: get(conditionOf, name) ?? null,
      answers,
      progress: progressOf(answers, target),
      reliability: a.reliability,
      consistency,
      agreement: withOthers.get(name) || null,
    };
    row.reasons = flagReasons(row);
    return row;
  });
}

/**
 * Progress per condition: annotators, answers and the share of the target reached
 * (`target` answers from each annotator of the condition).
 */
export function conditionProgress(rows, conditions, target) {
  return conditions.map((c) => {
    const mine = rows.filter((r) => r.condition === c.name);
    const answers = mine.reduce((n, r) => n + Math.min(r.answers, target), 0);
    return { name: c.name, annotators: mine.length, answers: mine.reduce((n, r) => n + r.answers, 0), progress: progressOf(answers, mine.length * target) };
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

/** The bars of pooled weights (mean ± std per group, in the record's feature order). */
export function pooledBars(weights, label = (g) => g) {
  return {
    categories: weights.features.map(label),
    values: weights.features.map((f) => weights.mean[f]),
    errors: weights.features.map((f) => weights.std[f]),
  };
}
