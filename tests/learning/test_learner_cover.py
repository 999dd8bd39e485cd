"""The learner's reach: the corners of what a costmap can say are shown, and an answer more
continues the chains where they stopped."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from backend.learning import SamplingBelief, make_candidates
from backend.learning.config import LearnerConfig
from backend.planning import plan_cells
from backend.planning.costs import MAX_COST_RATIO
from backend.planning.features import cell_combination, features_matrix
from backend.sight import visibility
from backend.world import World


def test_concealment_candidates_show_the_most_hidden_route_a_costmap_can_plan(
    make_flat_world: Callable[..., World],
) -> None:
    world = make_flat_world(16, 16)
    elevation = np.zeros(world.shape, np.float32)
    elevation[2:14, 8] = 3.0  # behind this ridge the ground hides the robot
    world = world.replace(elevation=elevation)
    vis = visibility(world, world.grid.cell_to_world(8, 0), exclusion_radius=0.0)
    start, goal = world.grid.cell_to_world(0, 6), world.grid.cell_to_world(15, 6)
    costs = np.ones(world.n_groups + 2)
    costs[-1] = MAX_COST_RATIO
    hidden_route, _ = plan_cells(
        cell_combination(world, "concealment", vis, costs), (0, 6), (15, 6)
    )
    best = features_matrix(world, [hidden_route], "concealment", gamma=vis, kind="metres")[0]
    assert best[-1] < 0.6 * best.sum()  # the route goes behind the ridge
    for seed in range(3):
        cand = make_candidates(
            world, start, goal, k=4, seed=seed, mode="concealment", gamma=vis,
            features="metres", cover_groups=True, inscribed_radius=0.0,
        )  # fmt: skip
        # No candidate is seen for fewer metres: the person is shown the most hidden route.
        assert cand.features[:, -1].min() == best[-1]


def test_an_answer_more_continues_the_chains_and_a_skip_keeps_the_samples() -> None:
    rng = np.random.default_rng(3)
    phi = rng.uniform(0.0, 50.0, (12, 4))
    cost = phi @ np.array([1.0, 1.5, 2.0, 3.0])
    answers: list[tuple[int, int, str]] = []
    for _ in range(8):
        i, j = (int(x) for x in rng.choice(12, 2, replace=False))
        answers.append((i, j, "a" if cost[i] < cost[j] else "b"))
    fresh = LearnerConfig.default().belief(4, seed=5, n_samples=200)
    before = fresh.update(phi, answers[:-1])
    after = before.update(phi, answers)
    np.testing.assert_array_equal(after.samples, fresh.update(phi, answers).samples)
    skipped = after.update(phi, [*answers, (0, 1, "skip")])
    np.testing.assert_array_equal(skipped.samples, after.samples)
    # Undo back to before the last answer and a skip: the samples after seven answers.
    undone = after.update(phi, [*answers[:-1], (2, 3, "skip")])
    np.testing.assert_array_equal(undone.samples, before.samples)
    assert isinstance(undone, SamplingBelief)


def test_plans_lean_only_on_what_the_answers_are_sure_of() -> None:
    from backend.learning.config import plan_costs

    rng = np.random.default_rng(0)
    # Feature 0 (road) and 1 (grass) are well known; feature 2 (a terrain few candidates
    # cross) is anywhere between as cheap as road and three times dearer.
    cost = np.column_stack([np.ones(400), np.full(400, 1.5), rng.uniform(0.9, 3.0, 400)])
    phi = np.array([[60.0, 40.0, 0.0], [20.0, 20.0, 60.0], [0.0, 100.0, 10.0]])
    planned = plan_costs(-cost, phi)
    # The best path shown (row 0) crosses road and grass: their ratio is the samples' median.
    assert planned[1] / planned[0] == pytest.approx(1.5)
    # The third terrain is planned at its 90th percentile, not its median (about 1.95).
    assert planned[2] == pytest.approx(np.quantile(cost[:, 2], 0.9), rel=1e-9)
    assert plan_costs(-cost, phi, quantile=0.5)[2] == pytest.approx(np.median(cost[:, 2]))
    with pytest.raises(ValueError, match="quantile"):
        plan_costs(-cost, phi, quantile=0.2)
    with pytest.raises(ValueError, match="candidate features"):
        plan_costs(-cost, phi[:, :2])
