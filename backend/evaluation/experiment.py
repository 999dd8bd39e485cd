"""The thesis's experiments (its chapter 5), run with simulated experts whose true weights are known.

For each seed a simulated expert with hidden traversability and concealment
weights trains both learners the way the thesis's human did:

* **PbIRL** answers pair queries (mutual information over candidate
  trajectories, a softmax user; ``backend.learning``), ``queries`` per
  affordance (the thesis: 60 interactions in all); the expert judges a path
  by its terrain and its length (:func:`expert_weights`), the learner sees the
  terrain shares only, or also the length ratio in the length-feature ablation;
* **IOC** drives ``demonstrations`` paths of about ``demo_seconds`` per
  affordance (the thesis: 5 of 30 s each), through
  :class:`~backend.ioc.demonstrations.SimulatedDriver` on the true-weight
  costmap, and MaxEnt IRL (:func:`~backend.ioc.fit_ioc`) fits them.

Then both, and the true weights, plan the same missions (start, goal,
adversary) in the three mission contexts of the thesis's Table 4.2, and every
path is scored with :func:`~backend.planning.path_metrics` on the *true*
costmap: distance and failures (Tables 5.1 / 5.2), unconcealed fraction
(Table 5.3), both for the balanced context (Table 5.4), and the regret against
the true-weight plan, which the thesis could not measure. Two ablations: the
length feature in PbIRL, and the inflation layer (how many missions planned
without it touch an inscribed or lethal cell: the thesis's stuck robot).

The path-following check (``EvaluationConfig.execution``; the collisions of
the thesis's Table 5.2 came from its local planner, not from the global plan):
every model's path in every context, planned with and without the inflation
layer, is driven by the Warthog's footprint with a pure-pursuit controller
(:func:`~backend.planning.simulate_execution`): whether it arrives, its
collisions with lethal cells and entries into keep-out zones, its least
clearance and its time.

Annotators (``EvaluationConfig.annotator``): ``"thesis"`` is the thesis's
simulated expert above; ``"person"`` is a person-like annotator
(:class:`~backend.learning.person.PersonLikeAnnotator`, see
:mod:`backend.evaluation.people`) who judges a path by its total cost on their
own costs (traversability: the thesis costmap of the true weights;
concealment: a metre in sight costs ten hidden ones), with k, lapse and a
just-noticeable difference; the IOC driver then drives on the costmap of those
weights (capped at its cost ratio), IOC fits the same metres features, and
every path is scored on it. The learner
(``EvaluationConfig.learner``) is :meth:`LearnerConfig.default` or the thesis's.

Everything is deterministic from the configuration's seeds. Each mission is
solved on the bounding box of its start, goal and adversary plus a margin
(``World.crop``, which keeps the map frame), so that a 1280 x 1280 world
evaluates in minutes; the adversary's line of sight to any cell of the box
stays inside it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.evaluation.people import (
    NO_INFLATION,
    expressible_weights,
    person_concealment_weights,
    person_cost_per_metre,
)
from backend.ioc import fit_ioc
from backend.ioc.demonstrations import SimulatedDriver
from backend.learning import SamplingBelief, SimulatedExpert, alignment, select_query
from backend.learning.candidates import make_candidates
from backend.learning.config import LearnerConfig
from backend.learning.person import PersonLikeAnnotator, PersonNoise
from backend.planning import (
    CONTEXTS,
    INSCRIBED,
    WARTHOG_CIRCUMSCRIBED_RADIUS_M,
    InflationParams,
    PlanningError,
    PurePursuit,
    build_costmap,
    modified_hausdorff,
    normalize_weights,
    path_metrics,
    plan_path,
    simulate_execution,
)
from backend.planning.costs import thesis_metres_weights
from backend.planning.features import trajectory_features
from backend.planning.passability import connected, standing_values
from backend.sight import visibility
from backend.world import World

Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: called as the work advances."""

MODELS: tuple[str, ...] = ("true", "pbirl", "ioc")
ANNOTATORS: tuple[str, ...] = ("thesis", "person")
LEARNERS: tuple[str, ...] = ("default", "thesis")

# What a careful expert of the flooded-grounds world values, before each seed's
# own variation: roads and sidewalks are fast, water and rock are slow; buildings,
# walls and trees hide best, open ground hides nothing; railway tracks (real maps
# only) are slow to cross and hide nothing. Groups not listed get 0.
BASE_TRAVERSABILITY: dict[str, float] = {
    "tree_bush": -0.5,
    "building_sidewalk_wall_fence": 0.4,
    "water": -1.0,
    "sand": -0.2,
    "rock": -0.6,
    "grass": 0.3,
    "road": 1.0,
    "rail": -0.4,
}
BASE_CONCEALMENT: dict[str, float] = {
    "tree_bush": 0.8,
    "building_sidewalk_wall_fence": 1.0,
    "water": 0.0,
    "sand": 0.0,
    "rock": 0.5,
    "grass": 0.05,
    "road": 0.0,
    "rail": 0.0,
}

THESIS_REFERENCE: dict[str, Any] = {
    "table_5_1_distance_m": {
        "goal (-30.06, -3.18)": {"ioc": 43.6, "pbirl": 44.5},
        "goal (-50, -20.18)": {"ioc": 68.8, "pbirl": 107.6},
    },
    "table_5_2_collisions": {
        "goal (-30.06, -3.18)": {"ioc": 0.0, "pbirl": 0.0},
        "goal (-50, -20.18)": {"ioc": 0.667, "pbirl": 0.6677},
    },
    "table_5_3_unconcealed": {
        "goal (-30.06, -3.18)": {"ioc": 0.993, "pbirl": 0.4997},
        "goal (-50, -20.18)": {"ioc": 0.889, "pbirl": 0.517},
    },
    "table_5_4_balanced_mean": {
        "ioc": {"distance_m": 55.16, "unconcealed": 0.3026},
        "pbirl": {"distance_m": 97.56, "unconcealed": 0.2118},
    },
    "effort": {"pbirl_interactions": 60, "ioc_demonstrations": 10, "ioc_demo_seconds": 30},
}
"""The thesis's own figures (its Tables 5.1-5.4 and section 6), quoted for reference."""


@dataclass(frozen=True)
class EvaluationConfig:
    """What to run. The defaults are the full run on the 1280 m demo world."""

    seeds: int = 8
    missions: int = 40
    """(start, goal, adversary) triples per seed."""
    queries: int = 30
    """PbIRL answers per affordance (the thesis: 60 interactions for both)."""
    candidates: int = 15
    """Trajectories per candidate pool (the thesis: 15)."""
    pools: int = 6
    """Candidate pools (start/goal pairs, and adversaries for concealment) per affordance."""
    pool_min_m: float = 60.0
    pool_max_m: float = 150.0
    demonstrations: int = 5
    """IOC demonstrations per affordance (the thesis: 5)."""
    demo_seconds: float = 30.0
    driver_speed: float = 1.5
    driver_noise: float = 0.3
    expert_beta: float = 30.0
    belief_samples: int = 400
    weight_spread: float = 0.15
    """Per-seed Gaussian variation of the true weights around the base values."""
    mission_min_m: float = 60.0
    mission_max_m: float = 200.0
    adversary_min_m: float = 20.0
    adversary_max_m: float = 40.0
    """The adversary stands this far from the start (the thesis: 20 m, in sight)."""
    start_in_sight: bool = True
    """Only missions whose start the adversary sees (the thesis's setup)."""
    avoid_groups: tuple[str, ...] = ("water",)
    """Groups a path may cross but no mission, pool, demonstration or adversary starts or ends in."""
    margin_m: float = 40.0
    ioc_curve: tuple[int, ...] = (1, 2, 3, 4, 5)
    """Numbers of demonstrations at which the IOC alignment is measured."""
    length_feature: bool = True
    """Also train PbIRL with the path-length feature and compare."""
    inflation_ablation: bool = True
    execution: bool = True
    """Follow every planned path with the robot's footprint, with and without the inflation
    layer (:func:`~backend.planning.simulate_execution`)."""
    path_plots: int = 3
    """Missions of the first seed whose paths are drawn."""
    annotator: str = "thesis"
    """Who answers and drives: "thesis" (the thesis's simulated expert) or "person"."""
    learner: str = "default"
    """PbIRL's configuration: "default" (:meth:`LearnerConfig.default`) or "thesis"."""
    person_steepness: float = 25.0
    person_lapse: float = 0.1
    person_threshold: float = 0.02

    def __post_init__(self) -> None:
        if self.annotator not in ANNOTATORS:
            raise ValueError(
                f"annotator must be one of {', '.join(ANNOTATORS)}; got {self.annotator!r}."
            )
        if self.learner not in LEARNERS:
            raise ValueError(f"learner must be one of {', '.join(LEARNERS)}; got {self.learner!r}.")

    def learner_config(self) -> LearnerConfig:
        """The PbIRL learner's :class:`LearnerConfig`."""
        return LearnerConfig.default() if self.learner == "default" else LearnerConfig.thesis()

    def person_noise(self) -> PersonNoise:
        return PersonNoise(
            steepness=self.person_steepness,
            lapse=self.person_lapse,
            threshold=self.person_threshold,
        )

    @classmethod
    def quick(cls) -> EvaluationConfig:
        """A small run for a laptop: minutes, not tens of minutes."""
        return cls(
            seeds=2,
            missions=8,
            queries=15,
            candidates=10,
            pools=2,
            pool_min_m=40.0,
            pool_max_m=90.0,
            demonstrations=3,
            demo_seconds=20.0,
            belief_samples=200,
            mission_min_m=40.0,
            mission_max_m=110.0,
            margin_m=25.0,
            ioc_curve=(1, 3),
            path_plots=2,
        )

    def with_seeds(self, seeds: int) -> EvaluationConfig:
        return replace(self, seeds=int(seeds))


# ---------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class Mission:
    """A start, goal and adversary in map metres, and the box it is solved in (cells of the world)."""

    start: tuple[float, float]
    goal: tuple[float, float]
    adversary: tuple[float, float]
    box: tuple[int, int, int, int]
    """(row0, row1, col0, col1) of the world."""


def _free_cells(world: World, avoid_groups: tuple[str, ...] = ()) -> NDArray[np.bool_]:
    """Where missions may start and end: free of obstacles (the obstacle-only costmap's graded
    cells) and not in one of ``avoid_groups`` (a robot does not start in a lake)."""
    free = np.asarray(build_costmap(world).values < INSCRIBED)
    for g in avoid_groups:
        if g in world.groups:
            free &= np.asarray(world.group_map) != world.group_names.index(g)
    return free


def _box(world: World, cells: NDArray[np.int64], margin_m: float) -> tuple[int, int, int, int]:
    pad = int(np.ceil(margin_m / world.resolution))
    lo = cells.min(axis=0) - pad
    hi = cells.max(axis=0) + pad + 1
    return (
        max(0, int(lo[0])),
        min(world.height, int(hi[0])),
        max(0, int(lo[1])),
        min(world.width, int(hi[1])),
    )


def _pick_near(
    rng: np.random.Generator,
    free_idx: NDArray[np.int64],
    centre: NDArray[np.int64],
    lo_m: float,
    hi_m: float,
    resolution: float,
) -> NDArray[np.int64] | None:
    d = np.hypot(*(free_idx - centre).T) * resolution
    ring = np.nonzero((d >= lo_m) & (d <= hi_m))[0]
    if ring.size == 0:
        return None
    return free_idx[ring[rng.integers(ring.size)]]


def sample_missions(
    world: World,
    n: int,
    rng: np.random.Generator,
    config: EvaluationConfig,
    free: NDArray[np.bool_] | None = None,
) -> list[Mission]:
    """``n`` missions: start and goal ``mission_min..max`` m apart, adversary near the start, all on free ground."""
    free = _free_cells(world, config.avoid_groups) if free is None else free
    free_idx = np.argwhere(free)
    if len(free_idx) < 3:
        raise ValueError("The world has too little free ground for missions.")
    out: list[Mission] = []
    for _ in range(200 * n):
        if len(out) == n:
            break
        s = free_idx[rng.integers(len(free_idx))]
        g = _pick_near(
            rng, free_idx, s, config.mission_min_m, config.mission_max_m, world.resolution
        )
        a = _pick_near(
            rng, free_idx, s, config.adversary_min_m, config.adversary_max_m, world.resolution
        )
        if g is None or a is None:
            continue
        cells = np.stack([s, g, a])
        pts = world.grid.cells_to_points(cells)
        box = _box(world, cells, config.margin_m)
        sub = world.crop(*box)
        inside = cells - np.array([box[0], box[2]])
        if not connected(standing_values(sub), inside[0], inside[1]):
            continue  # obstacles separate start and goal in the mission's map
        if config.start_in_sight:
            # As in the thesis: the robot starts in the adversary's direct line of sight.
            vis = visibility(sub, pts[2])
            if not vis.visible[s[0] - box[0], s[1] - box[2]]:
                continue
        out.append(
            Mission(
                start=(float(pts[0, 0]), float(pts[0, 1])),
                goal=(float(pts[1, 0]), float(pts[1, 1])),
                adversary=(float(pts[2, 0]), float(pts[2, 1])),
                box=box,
            )
        )
    if len(out) < n:
        raise ValueError(
            f"Could place only {len(out)} of {n} missions {config.mission_min_m:g}.."
            f"{config.mission_max_m:g} m long; the world may be too small for these distances."
        )
    return out


# ---------------------------------------------------------------------- experts
def true_weights(
    world: World, rng: np.random.Generator, spread: float
) -> dict[str, NDArray[np.float64]]:
    """The seed's hidden weights: the base values (or N(0, 1) for unknown groups) plus noise, unit norm."""
    out = {}
    for mode, base in (("traversability", BASE_TRAVERSABILITY), ("concealment", BASE_CONCEALMENT)):
        known = all(g in base for g in world.group_names)
        w = (
            np.array([base[g] for g in world.group_names])
            if known
            else rng.standard_normal(world.n_groups)
        )
        w = w + spread * rng.standard_normal(world.n_groups)
        if mode == "concealment":
            w = np.abs(w)  # hiding behind something is never worse than in the open
        out[mode] = w / np.linalg.norm(w)
    return out


def _features(
    world: World, cells: NDArray[np.int64], mode: str, gamma: Any, length: bool
) -> NDArray[np.float64]:
    return np.asarray(
        trajectory_features(world, cells, mode, gamma=gamma, length_feature=length), np.float64
    )


def expert_weights(weights: NDArray[np.float64], mode: str) -> NDArray[np.float64]:
    """The simulated expert's (G + 1,) weights: the true group weights, then the length ratio's.

    The expert judges a whole path, as the true costmap does. For traversability
    the planner's cost of a path is ``L * (3 - 2 w_n . phi)`` (``NEUTRAL_COST + COST_SCALE
    * (1 - w_n . phi)`` per metre, ``w_n`` the min-max normalised weights); to first
    order around a typical path (length ratio 1.1, ``w_n . phi`` 0.7) one unit of
    length ratio is worth ``1.6 / 2.2 * (max w - min w)`` of reward. Concealment
    is judged by what hides the path, not its length.
    """
    w = np.asarray(weights, np.float64)
    w_len = -1.6 / 2.2 * float(w.max() - w.min()) if mode == "traversability" else 0.0
    return np.append(w, w_len)


def _alignment(
    learned: NDArray[np.float64],
    weights: NDArray[np.float64],
    person: NDArray[np.float64] | None,
    mode: str,
    world: World,
) -> float:
    """Alignment of learned weights with the truth: group weights against the thesis's (centred
    cosine for traversability); metres weights (more than one per group) against the person's
    as a costmap holds them, or the thesis truth's metres weights (raw cosine of minus the costs
    per metre)."""
    if learned.size > world.n_groups:
        truth = (
            expressible_weights(person)
            if person is not None
            else thesis_metres_weights(world, weights, mode)
        )
        return alignment(learned, truth, "concealment")
    return alignment(learned, weights, mode)


def _learned(learner: LearnerConfig, belief: SamplingBelief, world: World) -> NDArray[np.float64]:
    """The weights to plan with (thesis: the groups' only, without the length ratio)."""
    w = np.asarray(learner.weights(belief), np.float64)
    return w[: world.n_groups] if learner.features == "thesis" else w


@dataclass
class _Pool:
    features: NDArray[np.float64]
    """(K, F) what the learner sees (groups, and the length ratio if it uses it)."""
    offset: int
    expert_features: NDArray[np.float64]
    """(K, G + 1) what the expert judges by: groups and the length ratio."""
    asked: set[frozenset[int]] = field(default_factory=set)
    judge: tuple[PersonLikeAnnotator, list[NDArray[np.int64]]] | None = None
    """A person-like annotator and the pool's paths, when a person answers."""


def train_pbirl(
    world: World,
    free: NDArray[np.bool_],
    weights: NDArray[np.float64],
    mode: str,
    config: EvaluationConfig,
    seed: int,
    *,
    length_feature: bool = False,
    progress: Progress | None = None,
    person: NDArray[np.float64] | None = None,
) -> dict[str, Any]:
    """Ask a simulated expert ``config.queries`` pair queries over candidate pools; the belief after each.

    With ``person`` (the person's metres weights in ``mode``) a person-like
    annotator answers instead, judging each pool's paths on their own costmap
    of the pool's crop, without the robot's inflation.

    Pools are candidate sets between random start/goal pairs (and, for
    concealment, with their own adversary near the start), each made on its
    own crop of the world. Queries cycle through the pools; a query compares
    two candidates of the same pool, as a human would be shown.
    """
    # The same pools and expert with and without the length feature: a clean ablation.
    rng = np.random.default_rng([seed, 101, mode == "concealment"])
    learner = LearnerConfig.thesis() if length_feature else config.learner_config()
    kind = learner.features
    free_idx = np.argwhere(free)
    pools: list[_Pool] = []
    blocks: list[NDArray[np.float64]] = []
    offset = 0
    tries = 0
    while len(pools) < config.pools and tries < 20 * config.pools:
        tries += 1
        s = free_idx[rng.integers(len(free_idx))]
        g = _pick_near(rng, free_idx, s, config.pool_min_m, config.pool_max_m, world.resolution)
        if g is None:
            continue
        cells = [s, g]
        a = None
        if mode == "concealment":
            a = _pick_near(
                rng, free_idx, s, config.adversary_min_m, config.adversary_max_m, world.resolution
            )
            if a is None:
                continue
            cells.append(a)
        box = _box(world, np.stack(cells), config.margin_m)
        sub = world.crop(*box)
        pts = world.grid.cells_to_points(np.stack(cells))
        gamma = None
        vis = None
        if a is not None:
            vis = visibility(sub, pts[2])
            gamma = vis.gamma
        try:
            cand = make_candidates(
                sub,
                pts[0],
                pts[1],
                k=config.candidates,
                seed=int(rng.integers(2**31)),
                mode=mode,
                gamma=vis if kind == "metres" else gamma,
                features=kind,
                cover_groups=learner.cover_groups,
            )
        except ValueError:
            continue
        if len(cand.trajectories) < 2:
            continue
        full = np.stack([_features(sub, t.cells, mode, gamma, True) for t in cand.trajectories])
        if kind == "metres":
            phi = cand.features
        else:
            phi = full if length_feature else full[:, :-1]
        if float(np.ptp(phi, axis=0).max()) < 1e-9:
            continue  # every candidate alike (e.g. nothing hides any of them): no answer informs
        judge = None
        if person is not None:
            judge = (
                PersonLikeAnnotator(
                    person_cost_per_metre(sub, mode, vis, person),
                    sub.resolution,
                    config.person_noise(),
                    seed=int(rng.integers(2**31)),
                ),
                [t.cells for t in cand.trajectories],
            )
        pools.append(_Pool(features=phi, offset=offset, expert_features=full, judge=judge))
        blocks.append(phi)
        offset += len(phi)
    if not pools:
        raise ValueError(
            f"Could not make candidate trajectories that differ in {mode} features on this world "
            f"in {tries} tries; a larger world or other pool distances may help."
        )
    all_phi = np.concatenate(blocks)
    n_feat = all_phi.shape[1]
    expert = SimulatedExpert(
        expert_weights(weights, mode), beta=config.expert_beta, mode=mode, seed=seed
    )
    belief = learner.belief(n_feat, seed=seed, n_samples=config.belief_samples, mode=mode)
    belief = belief.update(all_phi, [])
    answers: list[tuple[int, int, str]] = []
    times: list[float | None] = []
    curve: list[float] = []
    q_rng = np.random.default_rng([seed, 202])
    for q in range(config.queries):
        pool = pools[q % len(pools)]
        try:
            i, j = select_query(
                pool.features, belief, acquisition=learner.acquisition, asked=pool.asked, rng=q_rng
            )
        except ValueError:
            continue  # this pool is exhausted
        pool.asked.add(frozenset((i, j)))
        seconds: float | None = None
        if pool.judge is not None:
            person_judge, paths = pool.judge
            choice, seconds = person_judge.respond(paths[i], paths[j])
        else:
            choice = expert.answer(pool.expert_features[i], pool.expert_features[j])
        answers.append((pool.offset + i, pool.offset + j, choice))
        times.append(seconds)
        belief = belief.update(all_phi, answers, times)
        curve.append(_alignment(_learned(learner, belief, world), weights, person, mode, world))
        if progress is not None:
            progress(f"PbIRL {mode}{' +length' if length_feature else ''}", q + 1, config.queries)
    learned = _learned(learner, belief, world)
    return {
        "features": kind,
        "weights": learned,
        "alignment_curve": curve,
        "answers": len(answers),
        "length_weight": float(belief.mean[-1]) if length_feature else None,
        "candidates": int(len(all_phi)),
    }


def train_ioc(
    world: World,
    free: NDArray[np.bool_],
    weights: NDArray[np.float64],
    mode: str,
    config: EvaluationConfig,
    seed: int,
    progress: Progress | None = None,
    person: NDArray[np.float64] | None = None,
) -> dict[str, Any]:
    """Drive ``config.demonstrations`` noisy optimal paths with the true weights and fit IOC to them.

    With ``person`` (their metres weights) the driver drives on the person's own
    costmap and IOC fits the metres features.

    Traversability demonstrations go anywhere on the map; concealment ones are
    driven in sight of one adversary (as the thesis's were, in one session),
    on a crop of the world around it.
    """
    rng = np.random.default_rng([seed, 303, mode == "concealment"])
    metres = config.demo_seconds * config.driver_speed
    kind = "thesis" if person is None else "metres"
    driver = SimulatedDriver(
        weights if person is None else person,
        noise=config.driver_noise,
        mode=mode,
        seed=seed,
        speed=config.driver_speed,
        features=kind,
    )
    sub, allowed = world, free
    gamma: Any = None
    if mode == "concealment":
        free_idx = np.argwhere(free)
        a = free_idx[rng.integers(len(free_idx))]
        box = _box(world, a[None, :], 2.0 * metres)
        sub = world.crop(*box)
        allowed = free[box[0] : box[1], box[2] : box[3]]
        vis = visibility(sub, world.grid.cells_to_points(a[None, :])[0])
        gamma = vis if kind == "metres" else vis.gamma
    demos = driver.random_demonstrations(
        sub,
        config.demonstrations,
        gamma,
        min_metres=0.8 * metres,
        max_metres=1.0 * metres,
        allowed=allowed,
    )
    curve: dict[int, float] = {}
    fit = None
    counts = sorted({n for n in config.ioc_curve if n < config.demonstrations})
    counts.append(config.demonstrations)
    for done, n in enumerate(counts, start=1):
        fit = fit_ioc(
            sub, [d.cells for d in demos[:n]], mode, gamma=gamma, frame="cells", features=kind
        )
        curve[n] = _alignment(fit.weights, weights, person, mode, world)
        if progress is not None:
            progress(f"IOC {mode}", done, len(counts))
    assert fit is not None
    return {
        "features": kind,
        "weights": np.asarray(fit.weights, np.float64),
        "alignment_curve": curve,
        "demonstrations": len(demos),
        "demo_seconds": float(sum(d.seconds for d in demos)),
        "demo_metres": float(sum(d.metres for d in demos)),
        "fit": fit.to_dict(),
    }


# ---------------------------------------------------------------------- missions
def _costmap(
    world: World,
    weights: Mapping[str, Any],
    context: str,
    sight: Any,
    inflation: InflationParams | None = None,
):
    """The costmap of a model (weights per mode, and ``"features"``: their kind) in a context."""
    a_t, a_c = CONTEXTS[context]
    kind = weights.get("features", "thesis")
    gamma = sight if kind == "metres" else getattr(sight, "gamma", sight)
    return build_costmap(
        world,
        traversability=weights["traversability"] if a_t > 0 else None,
        concealment=weights["concealment"] if a_c > 0 else None,
        gamma=gamma if a_c > 0 else None,
        context=(a_t, a_c),
        inflation=inflation,
        features=kind,
    )


def run_mission(
    world: World,
    mission: Mission,
    models: Mapping[str, Mapping[str, Any]],
    config: EvaluationConfig,
) -> dict[str, Any]:
    """Plan the mission with every model in every context; score each path on the true costmap."""
    sub = world.crop(*mission.box)
    vis = visibility(sub, mission.adversary)
    out: dict[str, Any] = {
        "start": list(mission.start),
        "goal": list(mission.goal),
        "adversary": list(mission.adversary),
        "box": list(mission.box),
        "contexts": {},
        "paths": {},
    }
    without: dict[tuple[str, str], NDArray[np.int64] | str] = {}
    """(context, model) -> the cells planned without the inflation layer, or why none."""
    if config.execution:
        out["execution"] = {}
    for context in CONTEXTS:
        truth = _costmap(sub, models["true"], context, vis)
        rows: dict[str, Any] = {}
        true_cells = None
        followed: dict[str, Any] = {}
        for name, weights in models.items():
            costmap = truth if name == "true" else _costmap(sub, weights, context, vis)
            if config.execution:
                bare = _costmap(sub, weights, context, vis, inflation=NO_INFLATION)
                without[(context, name)] = _plan_cells(bare, mission)
                followed[name] = {
                    "with": None,
                    "without": _follow(sub, bare, without[(context, name)]),
                }
            try:
                planned = plan_path(costmap, mission.start, mission.goal)
                cells = planned.cells
            except PlanningError as exc:
                rows[name] = {**path_metrics(sub, None), "error": str(exc)}
                if config.execution:
                    followed[name]["with"] = _follow(sub, costmap, str(exc))
                continue
            if config.execution:
                followed[name]["with"] = _follow(sub, costmap, cells)
            m = path_metrics(sub, cells, costmap=truth, visible=vis.visible)
            if name == "true":
                true_cells = cells
            rows[name] = {
                k: m[k]
                for k in ("length_m", "unconcealed_fraction", "cost", "failure", "min_clearance_m")
            }
            out["paths"][f"{context}/{name}"] = sub.grid.cells_to_points(cells).round(2).tolist()
        best = rows.get("true", {}).get("cost")
        for name, row in rows.items():
            cost = row.get("cost")
            row["regret"] = (
                None if cost is None or best is None or best <= 0 else float(cost / best - 1.0)
            )
            key = f"{context}/{name}"
            if true_cells is not None and key in out["paths"]:
                row["mhd_to_true_m"] = modified_hausdorff(
                    sub.grid.points_to_cells(np.asarray(out["paths"][key])),
                    true_cells,
                    resolution=sub.resolution,
                )
        out["contexts"][context] = rows
        if config.execution:
            out["execution"][context] = followed
    if config.inflation_ablation:
        bare_plans = {name: without.get(("traverse", name)) for name in models}
        out["inflation"] = _inflation_ablation(
            sub, mission, models, out["contexts"]["traverse"], bare_plans
        )
    return out


def _plan_cells(costmap: Any, mission: Mission) -> NDArray[np.int64] | str:
    """The mission's planned cells on ``costmap``, or why there is no plan."""
    try:
        return plan_path(costmap, mission.start, mission.goal).cells
    except PlanningError as exc:
        return str(exc)


def _follow(sub: World, costmap: Any, cells: NDArray[np.int64] | str) -> dict[str, Any]:
    """The path-following check of a plan on ``costmap`` (whose lethal cells are the obstacles).

    A plan that could not be made is a run that did not complete, with the reason. The
    least clearance is None when no obstacle came within the controller's clearance
    horizon (kept beside it).
    """
    if isinstance(cells, str):
        return {"completed": False, "planned": False, "error": cells}
    controller = PurePursuit()
    report = simulate_execution(costmap, sub.grid.cells_to_points(cells), controller=controller)
    return {
        "completed": report.completed,
        "planned": True,
        "collided": report.collided,
        "collisions": report.collisions,
        "keepout_entries": report.keepout_entries,
        "collided_with": list(report.collided_with),
        "min_clearance_m": report.min_clearance_m,
        "clearance_horizon_m": controller.clearance_horizon,
        "time_s": report.time_s,
        "distance_m": report.distance_m,
    }


def _inflation_ablation(
    sub: World,
    mission: Mission,
    models: Mapping[str, Mapping[str, Any]],
    with_inflation: Mapping[str, Any],
    planned: Mapping[str, NDArray[np.int64] | str | None] | None = None,
) -> dict[str, Any]:
    """Plan the traverse context with and without the inflation layer; how close does the path pass?

    A path cell closer to an obstacle than the robot's circumscribed radius
    (1.03 m for the Warthog) collides for some heading: that is a "touch", the
    thesis's stuck robot. (At 1 m cells the inscribed radius, 0.69 m, only
    forbids the obstacle cells themselves.) ``planned`` gives, per model, the cells
    (or the reason there are none) already planned without inflation.
    """
    rows: dict[str, Any] = {}
    for name, weights in models.items():
        cells = None if planned is None else planned.get(name)
        if cells is None:
            costmap = _costmap(sub, weights, "traverse", None, inflation=NO_INFLATION)
            cells = _plan_cells(costmap, mission)
        row: dict[str, Any] = {}
        if isinstance(cells, str):
            row["without"] = {"touches": None, "error": cells}
        else:
            m = path_metrics(sub, cells)
            row["without"] = _clearance_row(m["min_clearance_m"], m["length_m"])
        w = with_inflation.get(name, {})
        row["with"] = _clearance_row(w.get("min_clearance_m"), w.get("length_m"))
        rows[name] = row
    return rows


def _clearance_row(clearance: float | None, length: float | None) -> dict[str, Any]:
    touches = (
        None
        if length is None
        else clearance is not None and clearance < WARTHOG_CIRCUMSCRIBED_RADIUS_M
    )
    return {"touches": touches, "min_clearance_m": clearance, "length_m": length}


# ---------------------------------------------------------------------- the run
def run_evaluation(
    world: World,
    config: EvaluationConfig | None = None,
    *,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Run every experiment on ``world``; the results as plain JSON-ready data.

    See :func:`backend.evaluation.report.write_report` for the tables and plots.
    """
    config = config or EvaluationConfig()
    t0 = time.perf_counter()
    free = _free_cells(world, config.avoid_groups)
    seeds: list[dict[str, Any]] = []
    for seed in range(config.seeds):
        t_seed = time.perf_counter()
        rng = np.random.default_rng([seed, 7])
        truth = true_weights(world, rng, config.weight_spread)
        person: dict[str, NDArray[np.float64]] | None = None
        if config.annotator == "person":
            person = {
                "traversability": thesis_metres_weights(world, truth["traversability"]),
                "concealment": person_concealment_weights(world),
            }

        def tick(stage: str, done: int, total: int, _seed: int = seed) -> None:
            if progress is not None:
                progress(f"seed {_seed + 1}/{config.seeds}: {stage}", done, total)

        def of(
            m: str, _person: dict[str, NDArray[np.float64]] | None = person
        ) -> NDArray[np.float64] | None:
            return None if _person is None else _person[m]

        pbirl = {
            m: train_pbirl(world, free, truth[m], m, config, seed, progress=tick, person=of(m))
            for m in truth
        }
        ioc = {
            m: train_ioc(world, free, truth[m], m, config, seed, progress=tick, person=of(m))
            for m in truth
        }
        pbirl_len = None
        if config.length_feature and person is None:
            pbirl_len = train_pbirl(
                world, free, truth["traversability"], "traversability", config, seed,
                length_feature=True, progress=tick,
            )  # fmt: skip
        models: dict[str, dict[str, Any]] = {
            "true": {**truth, "features": "thesis"} if person is None else {**person, "features": "metres"},
            "pbirl": {**{m: pbirl[m]["weights"] for m in truth}, "features": pbirl["traversability"]["features"]},
            "ioc": {**{m: ioc[m]["weights"] for m in truth}, "features": ioc["traversability"]["features"]},
        }  # fmt: skip
        if pbirl_len is not None and pbirl["concealment"]["features"] == "thesis":
            models["pbirl_length"] = {
                "traversability": pbirl_len["weights"],
                "concealment": pbirl["concealment"]["weights"],
                "features": "thesis",
            }
        missions = sample_missions(
            world, config.missions, np.random.default_rng([seed, 404]), config, free
        )
        results = []
        for k, mission in enumerate(missions):
            row = run_mission(world, mission, models, config)
            if seed > 0 or k >= config.path_plots:
                del row["paths"]  # only the plotted missions keep theirs: results.json stays small
            results.append(row)
            tick("missions", k + 1, len(missions))
        seeds.append(
            {
                "seed": seed,
                "true_weights": {m: truth[m].tolist() for m in truth},
                "person_weights": None
                if person is None
                else {m: person[m].tolist() for m in person},
                "pbirl": {m: _jsonable(pbirl[m]) for m in truth},
                "ioc": {m: _jsonable(ioc[m]) for m in truth},
                "pbirl_length": _jsonable(pbirl_len) if pbirl_len is not None else None,
                "alignment": {
                    name: {
                        m: _alignment(models[name][m], truth[m], of(m), m, world)
                        for m in ("traversability", "concealment")
                    }
                    for name in models
                },
                "normalised_alignment": {
                    name: {
                        m: _alignment(models[name][m], truth[m], of(m), m, world)
                        if models[name]["features"] == "metres"
                        else alignment(
                            normalize_weights(models[name][m]), normalize_weights(truth[m]), m
                        )
                        for m in ("traversability", "concealment")
                    }
                    for name in models
                },
                "missions": results,
                "seconds": time.perf_counter() - t_seed,
            }
        )
    return {
        "world": {**world.summary(), "fingerprint": world.fingerprint},
        "config": _jsonable(asdict(config)),
        "models": list(models) if seeds else list(MODELS),
        "seeds": seeds,
        "thesis": THESIS_REFERENCE,
        "seconds": time.perf_counter() - t0,
    }


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x
