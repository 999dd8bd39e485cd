// The rules of the labelling page that do not touch the page: keys, double presses, when to stop.
//
// No DOM: `node --test tests/js/` runs these (make test).

/** The belief counts as converged from this convergence on (the API reports 0..1). */
export const CONVERGED = 0.95;
/** A second press of the same answer key within this time is the same press. */
export const DOUBLE_PRESS_MS = 500;

/** Map a key press ({key, ctrlKey, metaKey, altKey}) to an action of the labelling view, or null. */
export function keyAction(event) {
  if (event.ctrlKey || event.metaKey || event.altKey) return null;
  switch (event.key) {
    case "1": case "ArrowLeft": return "a";
    case "2": case "ArrowRight": return "b";
    case "3": case "=": return "equal";
    case "s": case "S": return "skip";
    case "z": case "Z": return "undo";
    case " ": case "Spacebar": return "replay";
    case "?": return "help";
    default: return null;
  }
}

/**
 * Whether an answer by key is the second press of the one just sent (counted once).
 * @param {{choice: string|null, at: number}} last the previous press
 */
export function isDoublePress(last, choice, now, source) {
  return source === "key" && last.choice === choice && now - last.at < DOUBLE_PRESS_MS;
}

/**
 * Whether a session is done: `target` answers given, or the belief converged (a `WeightsPublic`).
 * `untilTarget`: only the target counts (a study's session: every annotator gives as many answers).
 */
export function isFinished(weights, target, { untilTarget = false } = {}) {
  return weights.n_answers >= target || (!untilTarget && weights.convergence >= CONVERGED);
}
