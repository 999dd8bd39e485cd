"""Learning from person-like annotators, measured as a study would: planned missions against the truth.

One *session* (:func:`run_session`): a person-like annotator
(:class:`~backend.learning.person.PersonLikeAnnotator`) with its own costmap
answers ``max(checkpoints)`` pairs of ``candidates`` trajectories between a
mission's start and goal, chosen by a learner of a given
:class:`~backend.learning.config.LearnerConfig`; at each checkpoint the learned
weights become a costmap (the one mapping of :mod:`backend.planning.costs` for
the configuration's features), the mission is planned on it and scored on the
person's own costmap:

- traversability: the *regret*, the person's cost of the planned path over that
  of the plan on the person's costmap (the true-weight plan), minus one;
- concealment: the *gap*, the share of the planned path in the adversary's sight
  minus the true-weight plan's, in percentage points;

and over the whole session: the share of the pairs shown that the person could
not tell apart (*ambiguous*: relative cost difference below their threshold),
and, for traversability, the number of answers after which the learned ordering
of the terrain's costs per metre is right and stays right (Sinclair et al.,
RO-MAN 2025, on terrain cost learning).

What the person wants is one definition, their metres weights
(:attr:`SessionSetup.true_weights`, minus their cost per metre of each metres
feature). They judge a path by exactly those costs (:meth:`SessionSetup.person`:
the metres of the path times its cells' costs, no robot inflation), and the
*true-weight plan* every figure is measured against is the plan on the costmap
of those same weights (:meth:`SessionSetup.true_costmap`). A costmap holds
costs per metre within :data:`~backend.planning.costs.MAX_COST_RATIO` (3) of
each other, so where the person's own costs go past that ratio the reference is
the costmap's best: their weights capped by the one mapping,
:func:`~backend.planning.costs.ratio_costs` (:func:`expressible_weights`).

- traversability: the thesis costmap of true group weights
  (:func:`~backend.planning.costs.thesis_metres_weights`: groups 1..3 per metre,
  ungrouped ground 2), inside the cap: the person's plan is the reference;
- concealment: the labelling page asks for "less of the path in the adversary's
  line of sight", so the person counts the metres in sight and lets the length
  break near ties only: a metre in sight costs ten hidden ones, whatever hides it
  (:data:`PERSON_CONCEALMENT_COSTS`). No costmap can say ten; the reference is
  the capped costmap (a metre in sight three hidden ones), which plans the least
  in sight that any costmap within the cap plans (the metres in sight of the plan
  for a cost ratio never grow with the ratio, and its length never shrinks, so
  neither does its share in sight).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.learning.candidates import learner_candidates
from backend.learning.config import LearnerConfig
from backend.learning.optimizer import select_batch, select_query
from backend.learning.person import PersonLikeAnnotator, PersonNoise
from backend.planning import (
    InflationParams,
    PlanningError,
    build_costmap,
    path_metrics,
    plan_path,
)
from backend.planning.costs import (
    COST_SCALE,
    NEUTRAL_COST,
    normalize_weights,
    ratio_costs,
    thesis_metres_weights,
)
from backend.planning.features import cell_combination
from backend.world import World

NO_INFLATION = InflationParams(inscribed_radius=0.0, inflation_radius=0.0)
"""A costmap without the inflation layer (what a person judges; the inflation ablation)."""
PERSON_CONCEALMENT_COSTS = (1.0, 10.0)
"""A person's concealment cost per metre: hidden, in sight (the metres in sight count, the
length breaks near ties)."""


def person_concealment_weights(world: World) -> NDArray[np.float64]:
    """The person's concealment metres weights: every hidden feature -1, exposed -10."""
    hidden, seen = PERSON_CONCEALMENT_COSTS
    return np.append(np.full(world.n_groups + 1, -hidden), -seen)


def expressible_weights(weights: NDArray[np.float64]) -> NDArray[np.float64]:
    """Metres weights as a costmap holds them: minus the costs per metre of
    :func:`~backend.planning.costs.ratio_costs` (the cheapest feature 1, the others
    in proportion, capped at :data:`~backend.planning.costs.MAX_COST_RATIO`).

    Examples
    --------
    >>> expressible_weights(np.array([-1.0, -2.0, -10.0])).tolist()
    [-1.0, -2.0, -3.0]
    """
    return -(NEUTRAL_COST + COST_SCALE * ratio_costs(weights))


def person_cost_per_metre(
    world: World, mode: str, sight: Any, weights: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(H, W) a person's own cost per metre of every cell: their metres weights spread over
    the cells by the features' shares (:func:`~backend.planning.features.cell_combination`),
    uncapped; impassable (``inf``) where the world is lethal."""
    cost = cell_combination(world, mode, sight, -np.asarray(weights, np.float64))
    return np.where(world.lethal_mask, np.inf, cost)


@dataclass(frozen=True)
class SessionSetup:
    """One session's world (a crop), mission and person."""

    world: World
    start: tuple[float, float]
    goal: tuple[float, float]
    mode: str
    sight: Any
    """The adversary's Visibility on ``world`` (concealment; None for traversability)."""
    true_weights: NDArray[np.float64]
    """The person's metres weights in ``mode`` (minus costs per metre): what they judge by."""

    def person(self, noise: PersonNoise, seed: int) -> PersonLikeAnnotator:
        """The person, judging paths by their own costs per metre (no robot inflation).

        A person labelling paths weighs terrain and sight, not how near a path
        runs to an obstacle for the robot's footprint; the inflation layer is the
        planner's, added alike to the learned and the true costmap.
        """
        cost = person_cost_per_metre(self.world, self.mode, self.sight, self.true_weights)
        return PersonLikeAnnotator(cost, self.world.resolution, noise, seed)

    def true_costmap(self, inflation: InflationParams | None = None) -> Any:
        """The costmap of the person's weights (the reference plan's): the robot's (with
        inflation), or with ``inflation`` instead; a ratio past the cap is capped there."""
        if self.mode == "traversability":
            return build_costmap(
                self.world,
                traversability=self.true_weights,
                context="traverse",
                features="metres",
                inflation=inflation,
            )
        return build_costmap(
            self.world,
            concealment=self.true_weights,
            gamma=self.sight,
            context="conceal",
            features="metres",
            inflation=inflation,
        )


def learned_costmap(
    setup: SessionSetup,
    config: LearnerConfig,
    weights: NDArray[np.float64],
    uninformed: Sequence[int],
) -> Any:
    """The mission's costmap from learned ``weights`` of ``config``'s features."""
    kind = config.features
    if setup.mode == "traversability":
        return build_costmap(
            setup.world,
            traversability=weights,
            context="traverse",
            features=kind,
            uninformed={"traversability": list(uninformed)},
        )
    return build_costmap(
        setup.world,
        concealment=weights,
        gamma=setup.sight,
        context="conceal",
        features=kind,
        uninformed={"concealment": list(uninformed)},
    )


def cost_per_metre(
    config: LearnerConfig, weights: NDArray[np.float64], uninformed: Sequence[int] = ()
) -> NDArray[np.float64]:
    """Per-feature costs per metre a learner's weights stand for (groups first)."""
    if config.features == "metres":
        return NEUTRAL_COST + COST_SCALE * ratio_costs(weights, uninformed)
    return NEUTRAL_COST + COST_SCALE * (1.0 - normalize_weights(weights))


def ordering_right(
    learned: NDArray[np.float64], true: NDArray[np.float64], groups: Sequence[int]
) -> bool:
    """Whether the learned costs order every two of ``groups`` whose true costs differ (by > 1 %) rightly."""
    for a_pos, a in enumerate(groups):
        for b in groups[a_pos + 1 :]:
            if abs(true[a] - true[b]) <= 0.01 * min(true[a], true[b]):
                continue
            if (learned[a] - learned[b]) * (true[a] - true[b]) <= 0:
                return False
    return True


def _plan_metrics(setup: SessionSetup, costmap: Any, truth: Any) -> dict[str, Any] | None:
    try:
        cells = plan_path(costmap, setup.start, setup.goal).cells
    except PlanningError:
        return None
    visible = None if setup.sight is None else setup.sight.visible
    return path_metrics(setup.world, cells, costmap=truth, visible=visible)


def mission_score(
    setup: SessionSetup,
    config: LearnerConfig,
    weights: NDArray[np.float64],
    uninformed: Sequence[int] = (),
    *,
    truth: Any = None,
    true_plan: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The mission planned on learned ``weights``, scored on the person's costmap.

    Returns ``{"failed": bool}`` and, unless the plan failed, ``"regret"``
    (traversability: the planned path's cost over the true-weight plan's, minus
    one) or ``"gap"`` (concealment: its share in sight minus the true-weight
    plan's, in points). ``truth`` and ``true_plan`` (the person's costmap and its
    plan's metrics) are made when not given.
    """
    if truth is None:
        truth = setup.true_costmap()
    if true_plan is None:
        true_plan = _plan_metrics(setup, truth, truth)
        if true_plan is None or true_plan["cost"] is None:
            raise ValueError("The person's own costmap has no path for this mission.")
    costmap = learned_costmap(setup, config, weights, uninformed)
    m = _plan_metrics(setup, costmap, truth)
    row: dict[str, Any] = {"failed": m is None or m["cost"] is None}
    if not row["failed"] and m is not None:
        if setup.mode == "traversability":
            row["regret"] = float(m["cost"] / true_plan["cost"] - 1.0)
        else:
            row["gap"] = 100.0 * float(
                m["unconcealed_fraction"] - true_plan["unconcealed_fraction"]
            )
    return row


def run_session(
    setup: SessionSetup,
    config: LearnerConfig,
    noise: PersonNoise,
    seed: int,
    *,
    candidates: int = 15,
    checkpoints: Sequence[int] = (20, 30),
    belief_samples: int = 1000,
    sampler_seed: int = 0,
    on_answer: Callable[[int, tuple[int, int, str, float], Any], None] | None = None,
) -> dict[str, Any]:
    """One labelling session of a person-like annotator; the figures at each checkpoint.

    ``on_answer(n, (i, j, choice, seconds), belief)`` is called after each answer.
    ``sampler_seed`` is added to the belief's seed alone: the same person, candidates and
    first question, with other random numbers in the sampler.

    Returns
    -------
    dict with ``checkpoints`` ({n: {"regret" or "gap", "failed"}}), ``ambiguous``
    (share of shown pairs), ``answers`` (how many were given), ``ordering_at``
    (answers until the terrain ordering is right for good; None if never;
    traversability only), ``uncovered`` (groups no candidate crosses),
    ``beta`` (the inferred rationality at the end).
    """
    truth = setup.true_costmap()
    person = setup.person(noise, seed)
    cand = learner_candidates(
        setup.world,
        setup.start,
        setup.goal,
        config,
        k=candidates,
        seed=seed,
        mode=setup.mode,
        sight=setup.sight,
    )
    if len(cand) < 2:
        raise ValueError("Fewer than two candidates: no pair to ask.")
    phi = cand.features
    cells = [t.cells for t in cand.trajectories]
    belief = config.belief(
        phi.shape[1], seed=seed + sampler_seed, n_samples=belief_samples, mode=setup.mode
    )
    try:
        belief = belief.update(phi, [])
        informative = True
    except ValueError:
        # Every candidate alike in this learner's features (e.g. nothing hides any of them
        # by the thesis's gamma): no answer can teach it anything, and it plans with no
        # preference. The person still answers the pairs shown.
        informative = False
    no_preference = -np.ones(phi.shape[1]) if config.relative else np.ones(phi.shape[1])
    true_plan = _plan_metrics(setup, truth, truth)
    if true_plan is None or true_plan["cost"] is None:
        raise ValueError("The person's own costmap has no path for this mission.")
    n_max = min(max(checkpoints), len(cand) * (len(cand) - 1) // 2)
    answers: list[tuple[int, int, str]] = []
    times: list[float | None] = []
    asked: set[frozenset[int]] = set()
    ambiguous = 0
    out: dict[str, Any] = {"checkpoints": {}, "uncovered": list(cand.uncovered)}
    true_cost = cost_per_metre(LearnerConfig(), setup.true_weights)
    crossed = sorted(int(g) for g in np.nonzero(phi[:, : setup.world.n_groups].max(axis=0) > 0)[0])
    right_since: int | None = None
    rng = np.random.default_rng([seed, 17])
    pending: list[tuple[int, int]] = []
    for n in range(1, n_max + 1):
        if not pending and not informative:
            free = [(a, b) for a in range(len(cand)) for b in range(a + 1, len(cand))]
            free = [p for p in free if frozenset(p) not in asked]
            pending = [free[int(rng.integers(len(free)))]]
        if not pending:
            if config.batch is None:
                pending = [
                    select_query(phi, belief, acquisition=config.acquisition, asked=asked, rng=rng)
                ]
            else:
                b = min(config.batch_size, len(cand) * (len(cand) - 1) // 2 - len(asked))
                pending = select_batch(
                    phi, belief, b, acquisition=config.acquisition, method=config.batch,
                    asked=asked, rng=rng,
                )  # fmt: skip
        i, j = pending.pop(0)
        asked.add(frozenset((i, j)))
        choice, seconds = person.respond(cells[i], cells[j])
        ambiguous += int(person.ambiguous(cells[i], cells[j]))
        answers.append((i, j, choice))
        times.append(seconds)
        if informative:
            belief = belief.update(phi, answers, times)
        # The relative model's uninformed features keep their prior (tied to their block).
        uninformed = () if config.relative or not informative else belief.uninformed_groups
        weights = config.weights(belief) if informative else no_preference
        if setup.mode == "traversability":
            learned = cost_per_metre(config, weights, uninformed)
            ok = ordering_right(learned, true_cost, [g for g in crossed if g not in uninformed])
            right_since = (right_since or n) if ok else None
        if n in checkpoints:
            out["checkpoints"][n] = mission_score(
                setup, config, weights, uninformed, truth=truth, true_plan=true_plan
            )
        if on_answer is not None and informative:
            on_answer(n, (i, j, choice, seconds), belief)
    out["ambiguous"] = ambiguous / max(len(answers), 1)
    out["answers"] = len(answers)
    out["ordering_at"] = right_since if setup.mode == "traversability" else None
    out["informative"] = informative
    out["n_candidates"] = len(cand)
    if not informative:
        out.update(beta=None, weights=no_preference.tolist(), summary=None)
        return out
    out["beta"] = float(np.exp(np.log(belief.beta_samples).mean()))
    out["weights"] = config.weights(belief).tolist()
    out["summary"] = belief.summary(list(cand.feature_names))
    return out


def summarise_sessions(rows: Sequence[dict[str, Any]], checkpoint: int) -> dict[str, float]:
    """Mean and worst of the sessions' figures at ``checkpoint`` (regret in %, gap in points)."""
    regrets = [
        100.0 * r["checkpoints"][checkpoint]["regret"]
        for r in rows
        if "regret" in r["checkpoints"].get(checkpoint, {})
    ]
    gaps = [
        r["checkpoints"][checkpoint]["gap"]
        for r in rows
        if "gap" in r["checkpoints"].get(checkpoint, {})
    ]
    failed = sum(bool(r["checkpoints"].get(checkpoint, {}).get("failed")) for r in rows)
    amb = [100.0 * r["ambiguous"] for r in rows]
    order = [
        r["ordering_at"]
        for r in rows
        if r["ordering_at"] is not None or "regret" in r["checkpoints"].get(checkpoint, {})
    ]
    never = sum(o is None for o in order)
    order_n = [math.inf if o is None else float(o) for o in order]
    nan = float("nan")
    return {
        "regret_mean": float(np.mean(regrets)) if regrets else nan,
        "regret_worst": float(np.max(regrets)) if regrets else nan,
        "gap_mean": float(np.mean(gaps)) if gaps else nan,
        "gap_worst": float(np.max(gaps)) if gaps else nan,
        "ambiguous_mean": float(np.mean(amb)) if amb else nan,
        "ambiguous_worst": float(np.max(amb)) if amb else nan,
        "ordering_mean": float(np.mean([o for o in order_n if math.isfinite(o)]))
        if order_n and never < len(order_n)
        else nan,
        "ordering_never": float(never),
        "ordering_sessions": float(len(order_n)),
        "failed": float(failed),
        "sessions": float(len(rows)),
    }


def thesis_person_weights(world: World, weights: NDArray[np.float64]) -> NDArray[np.float64]:
    """A person whose traversability costs are the thesis costmap of true group ``weights``."""
    return thesis_metres_weights(world, weights)
