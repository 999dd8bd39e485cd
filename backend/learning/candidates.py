"""Candidate trajectories: K distinct start-to-goal paths spread over feature space.

The expert can only compare what it is shown, so the candidates must differ in
the terrain they cross (thesis, section 3.3, made systematic). Each attempt
plans an optimal path on a random costmap
(:class:`~backend.planning.corridor.CorridorPlanner`: random group weights, a
correlated random field, sometimes a via-point; coarse-to-fine on big maps).

A path is kept only if it differs from every path kept so far: Modified
Hausdorff distance (Dubuisson & Jain 1994) of at least ``min_separation``
metres. From a pool of ``pool_factor * k`` such paths, ``k`` are picked by
farthest-point selection in feature space, starting from the shortest path, so
the set covers the feature space rather than one corner of it.

With ``cover_groups`` the candidates cross every group the robot can reach
between start and goal (a group no candidate crosses can never be learned):
for each group the random attempts missed, a few attempts favour it and pass
through its cells nearest the start-goal segment, and the selection keeps the
path with the most metres on each group before spreading the rest. The groups
that still no path crosses are reported (:attr:`CandidateSet.uncovered`). With
metres features the spread is measured in metres per feature relative to the
paths' lengths, so the candidates differ by more than a person's
just-noticeable difference wherever the map allows it; and the candidates start
with the *corners* of what a costmap can say (:func:`_corner_paths`): for each
feature, the plan when its metres cost the most a costmap holds and every other
metre the least -- the most hidden route, the best way round each terrain --
planned before the random paths so that none near one keeps it out. Every plan
of a learned costmap trades the features within those extremes, so the person
is asked about the trade-offs the plan will make.

With ``contrast`` (a study's shared candidates, which every annotator's answers
price together) the set also holds a *contrast pair* for each feature: the
shortest candidate that crosses it, and its twin, which keeps to it but for the
feature's cells. Spread over feature space, candidates rarely differ in one
feature alone, and a terrain crossed only by a poor route loses every
comparison whatever it costs; a pair alike but for one terrain prices it. The
pairs take the places of the last farthest-point picks, so ``k`` stays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from backend.planning import PlanningError, modified_hausdorff, plan_cells
from backend.planning.corridor import CorridorPlanner
from backend.planning.costs import INSCRIBED, MAX_COST_RATIO, check_mode
from backend.planning.features import (
    cell_combination,
    check_kind,
    feature_names,
    features_matrix,
    gamma_array,
    n_features,
)
from backend.planning.inflation import InflationParams
from backend.planning.passability import check_standing, standing_values
from backend.robot.trajectory import resample_to_grid
from backend.world import World

if TYPE_CHECKING:  # for the annotation only: the configuration builds beliefs, not candidates
    from backend.learning.config import LearnerConfig


@dataclass(frozen=True)
class Trajectory:
    """One candidate path."""

    cells: NDArray[np.int64]
    """(N, 2) int64 (row, col) cells from start to goal."""
    points: NDArray[np.float64]
    """(N, 2) float64 [x, y] cell centres in metres."""
    features: NDArray[np.float64]
    """(G,) float64 features in the candidate set's mode (G + 1 with the length ratio)."""


@dataclass
class CandidateSet:
    """The candidates of one start/goal, and how many could be made."""

    trajectories: list[Trajectory]
    requested: int
    mode: str
    start: tuple[float, float]
    goal: tuple[float, float]
    message: str = ""
    """Empty when ``requested`` were made; otherwise says how many could be."""
    attempts: int = 0
    """Random costmaps planned on."""
    feature_names: tuple[str, ...] = field(default=())
    uncovered: tuple[str, ...] = ()
    """Groups the robot can reach between start and goal that no candidate crosses."""
    kind: str = "thesis"
    """The candidates' features: "thesis" or "metres"."""

    @property
    def features(self) -> NDArray[np.float64]:
        """(K, G) features of every candidate."""
        return np.array([t.features for t in self.trajectories]).reshape(len(self.trajectories), -1)

    def __len__(self) -> int:
        return len(self.trajectories)


def forbidden_cells(world: World, inscribed_radius: float | None = None) -> NDArray[np.bool_]:
    """(H, W) True where the robot cannot be: lethal, or within its inscribed radius of lethal."""
    radius = InflationParams().inscribed_radius if inscribed_radius is None else inscribed_radius
    return standing_values(world, radius) >= INSCRIBED


def free_point_near(
    world: World, point: ArrayLike, inscribed_radius: float | None = None
) -> tuple[float, float]:
    """The [x, y] centre of the allowed cell (see :func:`forbidden_cells`) nearest ``point``.

    Raises
    ------
    ValueError
        If the world has no allowed cell at all.
    """
    allowed = np.argwhere(~forbidden_cells(world, inscribed_radius))
    if allowed.size == 0:
        raise ValueError("Every cell of this world is an obstacle or next to one.")
    p = np.asarray(point, dtype=np.float64).reshape(1, 2)
    rc = world.grid.points_to_cells(p)[0]
    best = allowed[np.argmin(((allowed - rc) ** 2).sum(axis=1))]
    return world.grid.cell_to_world(int(best[0]), int(best[1]))


class _PathShape:
    """A path's points for the distance test, at two levels of thinning.

    Keeping every s-th cell of a path moves each of its points' distance to
    another path by at most ``s * sqrt(2) / 2`` cells, so the Modified Hausdorff
    distance of two thinned paths is within the sum of those of the exact one.
    The coarse level (~32 points) settles most pairs; only pairs near the
    separation are measured on the fine level.
    """

    def __init__(self, path: NDArray[np.int64], res: float, fine_step: int) -> None:
        self.coarse_step = max(1, len(path) // 32)
        self.coarse = path[:: self.coarse_step].astype(np.float64) * res
        self.coarse_tree = cKDTree(self.coarse)
        self.fine = path[::fine_step].astype(np.float64) * res
        self.fine_tree = cKDTree(self.fine)
        self.res = res

    def closer_than(self, other: _PathShape, separation: float) -> bool:
        err = (self.coarse_step + other.coarse_step) * math.sqrt(0.5) * self.res
        d = modified_hausdorff(
            self.coarse, other.coarse, trees=(self.coarse_tree, other.coarse_tree)
        )
        if d - err >= separation:
            return False
        if d + err < separation:
            return True
        d = modified_hausdorff(self.fine, other.fine, trees=(self.fine_tree, other.fine_tree))
        return d < separation


def make_candidates(
    world: World,
    start: ArrayLike,
    goal: ArrayLike,
    k: int = 15,
    seed: int = 0,
    *,
    mode: str = "traversability",
    gamma: Any = None,
    length_feature: bool = False,
    pool_factor: float = 2.0,
    min_separation: float | None = None,
    max_attempts: int | None = None,
    via_probability: float = 0.5,
    inscribed_radius: float | None = None,
    coarse_cells: int = 256,
    features: str = "thesis",
    cover_groups: bool = False,
    contrast: bool = False,
) -> CandidateSet:
    """``k`` distinct trajectories from ``start`` to ``goal``, spread over feature space.

    Parameters
    ----------
    world
        The terrain.
    start, goal
        [x, y] in metres.
    k
        How many candidates (the thesis used 15; up to a few hundred).
    seed
        Every random choice follows from it.
    mode
        "traversability" or "concealment": which features the candidates carry
        and spread over.
    gamma
        (H, W, G) concealment features (or the Visibility holding them): needed
        for concealment, and when given also used to vary the random costmaps.
    length_feature
        Append the length ratio to the features.
    pool_factor
        Distinct paths gathered per candidate wanted, before farthest-point selection.
    min_separation
        Least Modified Hausdorff distance in metres between two kept paths;
        default 1.5 % of the start-goal distance, at least two cells.
    max_attempts
        Random costmaps to try at most (default ``6 * k + 20``).
    via_probability
        Chance that an attempt goes through a random via-point.
    inscribed_radius
        Metres around lethal cells the robot cannot enter (default: the
        Warthog's 0.69 m of :class:`~backend.planning.inflation.InflationParams`).
    coarse_cells
        Above this many cells a side, plan coarse-to-fine (see the module docstring).
    features
        "thesis" (mean shares) or "metres" (path integrals; concealment then
        needs ``gamma`` to be the adversary's Visibility).
    cover_groups
        Make paths through every reachable group the random attempts missed,
        and keep one per group (see the module docstring).
    contrast
        Metres features: put in, within the same ``k``, a contrast pair for
        every feature (a path crossing it by :func:`contrast_margin` and its
        twin, which keeps to that path with the feature's cells closed; see
        :func:`_contrast_paths`), so that comparisons can price each terrain on
        its own. For a study's shared candidates, which many answers share.

    Raises
    ------
    ValueError
        If the start or goal is off the map, in an obstacle or within the
        inscribed radius of one, both are the same cell, or obstacles separate
        them; or for an unknown mode, or concealment without gamma.
    """
    check_mode(mode)
    check_kind(features)
    k = int(k)
    if k < 1:
        raise ValueError(f"Ask for at least one candidate; got k={k}.")
    radius = (
        InflationParams().inscribed_radius if inscribed_radius is None else float(inscribed_radius)
    )
    # The one passability rule and message, as the planner and the services check them.
    standing = standing_values(world, radius)
    forbidden = standing >= INSCRIBED
    s = check_standing(world.grid, standing, start, "start", inscribed_radius=radius, world=world)
    g = check_standing(world.grid, standing, goal, "goal", inscribed_radius=radius, world=world)
    if s == g:
        raise ValueError("The start and goal are in the same cell; move them apart.")
    gam = None if gamma is None else gamma_array(world, gamma)
    if mode == "concealment" and gam is None:
        raise ValueError(
            "Concealment candidates need gamma for the adversary: "
            "pass gamma=backend.sight.visibility(world, adversary)."
        )
    planner = CorridorPlanner(world, forbidden, gam, s, g, int(coarse_cells))
    first = planner.plan(np.random.default_rng([int(seed), 0]), neutral=True, via_probability=0.0)
    if first is None:
        # The only routes may leave the box around start and goal.
        planner = CorridorPlanner(world, forbidden, gam, s, g, int(coarse_cells), whole_map=True)
        first = planner.plan(
            np.random.default_rng([int(seed), 0]), neutral=True, via_probability=0.0
        )
    if first is None:
        try:
            first, _ = plan_cells(
                np.where(forbidden, np.inf, 1.0), s, g, resolution=world.resolution
            )
        except PlanningError:
            p, q = np.asarray(start, float).reshape(-1), np.asarray(goal, float).reshape(-1)
            raise ValueError(
                f"The goal [{q[0]:g}, {q[1]:g}] cannot be reached from the start [{p[0]:g}, {p[1]:g}]: "
                "obstacles separate them."
            ) from None
    res = world.resolution
    separation = (
        max(2.0 * res, 0.015 * planner.dist * res)
        if min_separation is None
        else float(min_separation)
    )
    pool_size = max(k, int(math.ceil(pool_factor * k)))
    attempts_max = 6 * k + 20 if max_attempts is None else int(max_attempts)

    pool: list[NDArray[np.int64]] = []
    shapes: list[_PathShape] = []

    def keep(path: NDArray[np.int64]) -> bool:
        """Add ``path`` to the pool unless it is within the separation of a kept one."""
        # Every fine_step-th cell moves the distance by well under a quarter of the
        # separation, and makes the test much cheaper on long paths.
        shape = _PathShape(path, res, max(1, int(separation / (4.0 * res))))
        if any(shape.closer_than(kept, separation) for kept in shapes):
            return False
        pool.append(path)
        shapes.append(shape)
        return True

    attempts = 0
    sight = gamma if features == "metres" else gam
    corners: list[int] = []
    if cover_groups and features == "metres":
        # The corners first, so that no random path near one keeps it out.
        keep(first)
        attempts = 1
        corners = _corner_paths(world, mode, sight, forbidden, s, g, keep, pool)
    while len(pool) < pool_size and attempts < attempts_max:
        if attempts == 0:
            path: NDArray[np.int64] | None = first
        else:
            rng = np.random.default_rng([int(seed), attempts])
            path = planner.plan(rng, neutral=False, via_probability=via_probability)
        attempts += 1
        if path is not None:
            keep(path)

    uncovered: list[int] = []
    if cover_groups:
        crossed = _groups_crossed(world, pool)
        for grp in sorted(planner.reachable_groups() - crossed):
            found = False
            for n in range(_COVER_ATTEMPTS):
                rng = np.random.default_rng([int(seed), 1_000_003, grp, n])
                path = planner.plan(rng, neutral=False, via_probability=0.0, favour=grp)
                attempts += 1
                if path is not None and grp in _groups_crossed(world, [path]) and keep(path):
                    found = True
                    break
            if not found:
                uncovered.append(grp)

    kind_args = {"length_feature": length_feature, "kind": features}
    feats = (
        features_matrix(world, pool, mode, gamma=sight, **kind_args)  # type: ignore[arg-type]
        if pool
        else np.zeros((0, world.n_groups))
    )
    if features == "metres":
        spread = feats / np.maximum(feats.sum(axis=1, keepdims=True), 1e-9)
    else:
        spread = feats
    first_rows = [0, *corners]
    if cover_groups and pool:
        group_metres = _group_metres(world, pool)
        for grp in range(world.n_groups):
            if group_metres[:, grp].max() > 0:
                first_rows.append(int(np.argmax(group_metres[:, grp])))
        first_rows = list(dict.fromkeys(first_rows))[: min(k, len(pool))]
    chosen = _farthest_points(spread, min(k, len(pool)), first_rows)
    if contrast and features == "metres" and len(chosen) >= 2:
        margin = contrast_margin(world, planner.dist)
        added, partners = _contrast_paths(
            world, mode, sight, forbidden, s, g, pool, chosen, feats, margin, keep
        )
        if added:
            new_paths = pool[len(feats) :]
            extra = features_matrix(world, new_paths, mode, gamma=sight, **kind_args)  # type: ignore[arg-type]
            feats = np.vstack([feats, extra])
            chosen = _make_room(feats, chosen, added, [0, *corners, *partners], margin, k)
    trajectories = [
        Trajectory(
            cells=pool[n],
            points=world.grid.cells_to_points(pool[n]),
            features=feats[n],
        )
        for n in chosen
    ]
    message = ""
    if len(trajectories) < k:
        message = (
            f"Only {len(trajectories)} distinct trajectories of the {k} asked for could be made "
            f"between these points in {attempts} attempts; the terrain leaves few different routes."
        )
    return CandidateSet(
        trajectories=trajectories,
        requested=k,
        mode=mode,
        start=tuple(world.grid.cell_to_world(*s)),
        goal=tuple(world.grid.cell_to_world(*g)),
        message=message,
        attempts=attempts,
        feature_names=feature_names(world, length_feature, mode=mode, kind=features),
        uncovered=tuple(world.group_names[grp] for grp in uncovered),
        kind=features,
    )


def contrast_margin(world: World, cells_apart: float) -> float:
    """Metres on a feature that count as crossing it, for the contrast recipe: 5 % of the
    start-goal distance (``cells_apart`` cells), at least three cells."""
    return max(3.0 * world.resolution, 0.05 * cells_apart * world.resolution)


def _contrast_paths(
    world: World,
    mode: str,
    sight: Any,
    forbidden: NDArray[np.bool_],
    start: tuple[int, int],
    goal: tuple[int, int],
    pool: list[NDArray[np.int64]],
    chosen: list[int],
    feats: NDArray[np.float64],
    margin: float,
    keep: Any,
) -> tuple[list[int], list[int]]:
    """A contrast pair for every feature: the paths to add to ``chosen``, appended to ``pool``.

    Candidates spread over feature space rarely differ by one feature alone, and
    a feature crossed only by a poor route loses every comparison whatever it
    costs, so no answer prices it. A pair that differs only where one of them
    crosses the feature does. For each feature the map has cells of, take the
    shortest chosen candidate that crosses it by ``margin`` (the one crossing it
    most, if none does, after trying its *hugging* variant: the cheapest path
    when its cells and the feature's cost a tenth of every other cell); its
    *twin* is the cheapest path keeping to it (its cells at a tenth of the cost)
    with the feature's cells closed. The pair (crossing, twin) differs by the
    feature's metres and what the twin drives instead. Returns the rows of
    ``pool`` to add and the chosen rows the added ones pair with (to keep).
    Deterministic: no random choice.
    """
    n_feat = feats.shape[1]
    res = world.resolution
    added: list[int] = []
    partners: list[int] = []

    def metres(path: NDArray[np.int64]) -> NDArray[np.float64]:
        return features_matrix(world, [path], mode, gamma=sight, kind="metres")[0]

    for f in range(n_feat):
        onehot = np.zeros(n_feat)
        onehot[f] = 1.0
        cells_f = cell_combination(world, mode, sight, onehot) > 0.5
        if not (cells_f & ~forbidden).any():
            continue
        crossing = [n for n in chosen if feats[n, f] >= margin]
        if crossing:
            base = min(crossing, key=lambda n: (float(feats[n].sum()), n))
        else:
            base = max(chosen, key=lambda n: (float(feats[n, f]), -n))
        base_path, base_f, partner = pool[base], float(feats[base, f]), base
        if base_f < margin:
            hug = _keeping_to(forbidden, base_path, start, goal, res, cheap=cells_f)
            if hug is not None:
                hug_f = float(metres(hug)[f])
                if hug_f >= margin and keep(hug):
                    added.append(len(pool) - 1)
                    base_path, base_f, partner = hug, hug_f, len(pool) - 1
        if base_f < margin:
            continue
        twin = _keeping_to(forbidden, base_path, start, goal, res, closed=cells_f)
        if twin is None or base_f - metres(twin)[f] < margin:
            continue
        same = [n for n, p in enumerate(pool) if len(p) == len(twin) and np.array_equal(p, twin)]
        if not same:
            # Beside its pair by construction: no separation test, the feature sets them apart.
            pool.append(twin)
            added.append(len(pool) - 1)
        elif same[0] not in chosen and same[0] not in added:
            added.append(same[0])  # a path of the pool already: shown now as the twin
        partners.append(partner)
    return added, partners


_KEEP_COST = 0.1
"""A contrast path's cost per metre on the cells it keeps to, against 1 elsewhere: it leaves
them only where it must (ten metres beside them cost what a hundred on them do)."""


def _keeping_to(
    forbidden: NDArray[np.bool_],
    base: NDArray[np.int64],
    start: tuple[int, int],
    goal: tuple[int, int],
    res: float,
    *,
    cheap: NDArray[np.bool_] | None = None,
    closed: NDArray[np.bool_] | None = None,
) -> NDArray[np.int64] | None:
    """The cheapest path when ``base``'s cells, and the ``cheap`` ones, cost
    :data:`_KEEP_COST` (a tenth) of every other cell and ``closed`` cells cannot be
    entered (None if that leaves no path)."""
    cost = np.ones(forbidden.shape)
    if cheap is not None:
        cost[cheap] = _KEEP_COST
    cost[base[:, 0], base[:, 1]] = _KEEP_COST
    if closed is not None:
        cost[closed] = np.inf
    cost[forbidden] = np.inf
    if not (np.isfinite(cost[start]) and np.isfinite(cost[goal])):
        return None
    try:
        path, _ = plan_cells(cost, start, goal, resolution=res)
    except PlanningError:
        return None
    return path


def _make_room(
    feats: NDArray[np.float64],
    chosen: list[int],
    added: list[int],
    protected: list[int],
    margin: float,
    k: int,
) -> list[int]:
    """``chosen`` with each of ``added``: after it while fewer than ``k``, then in the
    place of a late farthest-point pick.

    A pick is given up only if it is not ``protected`` (the shortest path, the
    corners, the paths the added ones pair with), not itself added, and no
    feature it crosses by ``margin`` is then crossed by fewer than two of the
    candidates (or fewer than it was). An added path no pick can give way to is
    left out.
    """
    out = list(chosen)
    keep_rows = set(protected) | set(added)
    for row in added:
        if len(out) < k:
            out.append(row)
            continue
        crossed = feats[out] >= margin
        with_new = crossed.sum(axis=0) + (feats[row] >= margin)
        for pos in range(len(out) - 1, -1, -1):
            victim = out[pos]
            if victim in keep_rows:
                continue
            after = with_new - crossed[pos]
            if np.any((after < np.minimum(2, with_new)) & crossed[pos]):
                continue
            out[pos] = row
            break
    return out


_COVER_ATTEMPTS = 4
"""Attempts per group the random costmaps missed, each through another of its cells."""


def _corner_paths(
    world: World,
    mode: str,
    sight: Any,
    forbidden: NDArray[np.bool_],
    start: tuple[int, int],
    goal: tuple[int, int],
    keep: Any,
    pool: list[NDArray[np.int64]],
) -> list[int]:
    """Metres features: the plans of the corners of the costs a costmap can hold, kept in ``pool``.

    For each feature, the cheapest path when its metres cost the most a costmap
    can say (:data:`~backend.planning.costs.MAX_COST_RATIO`) and every other
    metre the least: the routes that avoid each feature as hard as any learned
    costmap could (for concealment the most hidden route, for traversability
    the best way round each terrain). Every plan a learned costmap makes trades
    the features within these extremes, so pairs with them ask the person about
    the trade-offs the plan will make. Returns the pool rows of the corners kept
    (those not within the separation of a path already kept).
    """
    rows: list[int] = []
    n_feat = n_features(world, mode, "metres")
    for f in range(n_feat):
        costs = np.ones(n_feat)
        costs[f] = MAX_COST_RATIO
        per_metre = np.where(forbidden, np.inf, cell_combination(world, mode, sight, costs))
        try:
            path, _ = plan_cells(per_metre, start, goal, resolution=world.resolution)
        except PlanningError:
            continue
        if keep(path):
            rows.append(len(pool) - 1)
    return rows


def _groups_crossed(world: World, paths: list[NDArray[np.int64]]) -> set[int]:
    out: set[int] = set()
    for p in paths:
        out.update(int(v) for v in np.unique(world.group_map[p[:, 0], p[:, 1]]) if v >= 0)
    return out


def _group_metres(world: World, paths: list[NDArray[np.int64]]) -> NDArray[np.float64]:
    """(P, G) metres of each path on each group."""
    return features_matrix(world, paths, "traversability", kind="metres")[:, : world.n_groups]


def _farthest_points(
    features: NDArray[np.float64], k: int, first: list[int] | None = None
) -> list[int]:
    """``k`` row indices chosen farthest-first after ``first`` (default row 0, the shortest path)."""
    if k <= 0:
        return []
    chosen = list(first or [0])[:k]
    gap = np.min([np.linalg.norm(features - features[c], axis=1) for c in chosen], axis=0)
    while len(chosen) < k:
        gap[chosen] = -1.0
        nxt = int(np.argmax(gap))
        chosen.append(nxt)
        gap = np.minimum(gap, np.linalg.norm(features - features[nxt], axis=1))
    return chosen


def endpoint_tolerance(world: World, start: ArrayLike, goal: ArrayLike) -> float:
    """Metres a given trajectory's ends may lie from the start and the goal: 5 % of the
    start-goal distance, at least three cells (a recorded drive rarely starts on the spot)."""
    gap = float(np.hypot(*(np.asarray(goal, np.float64) - np.asarray(start, np.float64))))
    return max(3.0 * world.resolution, 0.05 * gap)


def given_candidates(
    world: World,
    trajectories: Sequence[ArrayLike],
    start: ArrayLike,
    goal: ArrayLike,
    *,
    mode: str = "traversability",
    gamma: Any = None,
    length_feature: bool = False,
) -> list[Trajectory]:
    """Candidates from trajectories given as [x, y] points (a robot's recorded drives, say).

    Each is resampled to the grid (the cells its points fall in, gaps filled with the
    8-connected straight line), and must start near ``start`` and end near ``goal``
    (within :func:`endpoint_tolerance`) and cross no lethal cell, as every generated
    candidate does; its features are those :func:`make_candidates` gives.

    Raises
    ------
    ValueError
        Naming the trajectory (by its position, from 1) and what is wrong: a point off
        the map, all its points in one cell, an end far from the start or goal, an
        obstacle crossed.

    Examples
    --------
    >>> from backend.world import Grid, World
    >>> world = World(classes=("grass", "rock"), labels=np.zeros((4, 8), np.uint8),
    ...               groups={"grass": ("grass",), "rock": ("rock",)})
    >>> [t] = given_candidates(world, [[[0.5, 1.5], [7.5, 1.5]]], [0.5, 1.5], [7.5, 1.5])
    >>> len(t.cells), t.features.tolist()
    (8, [1.0, 0.0])
    """
    check_mode(mode)
    tolerance = endpoint_tolerance(world, start, goal)
    ends = {"start": np.asarray(start, np.float64), "goal": np.asarray(goal, np.float64)}
    lethal = world.lethal_mask
    chains = []
    for k, given in enumerate(trajectories):
        where = f"'trajectories' item {k + 1}"
        points = np.asarray(given, np.float64).reshape(-1, 2)
        if len(points) < 2 or not np.isfinite(points).all():
            raise ValueError(
                f"{where.capitalize()} must be at least two [x, y] points of finite numbers."
            )
        chain = resample_to_grid(points, world.grid, source=where)
        for name, point in (("start", points[0]), ("goal", points[-1])):
            off = float(np.hypot(*(point - ends[name])))
            if off > tolerance:
                raise ValueError(
                    f"{where.capitalize()} {'starts' if name == 'start' else 'ends'} at "
                    f"[{point[0]:.6g}, {point[1]:.6g}], {off:.1f} m from the {name} "
                    f"[{ends[name][0]:.6g}, {ends[name][1]:.6g}]; a candidate must run from the "
                    f"start to the goal (within {tolerance:.1f} m)."
                )
        blocked = lethal[chain[:, 0], chain[:, 1]]
        if blocked.any():
            r, c = (int(v) for v in chain[int(np.argmax(blocked))])
            x, y = world.grid.cell_to_world(r, c)
            raise ValueError(
                f"{where.capitalize()} crosses an obstacle ({world.classes[int(world.labels[r, c])]}) "
                f"at [{x:.6g}, {y:.6g}]; a candidate must keep to ground the robot can drive."
            )
        chains.append(chain)
    if not chains:
        return []
    feats = features_matrix(world, chains, mode, gamma=gamma, length_feature=length_feature)
    return [
        Trajectory(cells=chain, points=world.grid.cells_to_points(chain), features=feats[n])
        for n, chain in enumerate(chains)
    ]


def learner_candidates(
    world: World,
    start: ArrayLike,
    goal: ArrayLike,
    config: LearnerConfig,
    *,
    mode: str = "traversability",
    k: int = 15,
    seed: int = 0,
    sight: Any = None,
    contrast: bool = False,
) -> CandidateSet:
    """The candidates a learner of ``config`` compares: its features' kind, its group cover.

    The one recipe for a session's (or a study's shared) candidate set, so that
    the features a belief or a pooled model of ``config`` reads are those the
    annotators were shown. ``sight`` is the adversary's Visibility (needed for
    concealment; thesis features read its gamma, metres features all of it).
    ``contrast`` adds a contrast pair per feature (see :func:`make_candidates`):
    what a study's shared candidates take.
    """
    return make_candidates(
        world,
        start,
        goal,
        k=k,
        seed=seed,
        mode=mode,
        gamma=sight,
        features=config.features,
        cover_groups=config.cover_groups,
        contrast=contrast,
    )
