"""The study's reference: what the person wants is one definition, judged and planned alike."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from backend.evaluation.people import (
    PERSON_CONCEALMENT_COSTS,
    SessionSetup,
    expressible_weights,
    person_concealment_weights,
)
from backend.learning.person import PersonNoise
from backend.planning import path_metrics, plan_path, travel_cost
from backend.planning.costs import MAX_COST_RATIO
from backend.planning.features import features_matrix
from backend.sight import visibility
from backend.world import World


def _ridge_world(make_flat_world: Callable[..., World]) -> World:
    world = make_flat_world(16, 16)
    elevation = np.zeros(world.shape, np.float32)
    elevation[2:14, 8] = 3.0  # a ridge: the cells behind it are hidden by the ground alone
    return world.replace(elevation=elevation)


def test_the_person_judges_metres_in_sight_past_what_a_costmap_can_say(
    make_flat_world: Callable[..., World],
) -> None:
    world = _ridge_world(make_flat_world)
    vis = visibility(world, world.grid.cell_to_world(8, 0), exclusion_radius=0.0)
    weights = person_concealment_weights(world)
    hidden, seen = PERSON_CONCEALMENT_COSTS
    assert seen / hidden > MAX_COST_RATIO  # the metres in sight count; the length breaks ties
    setup = SessionSetup(world, (0.5, 0.5), (15.5, 15.5), "concealment", vis, weights)
    person = setup.person(PersonNoise(lapse=0.0), seed=0)
    # Their own cost of a path: metres hidden once, metres in sight ten times, exactly.
    path = np.array([[6, c] for c in range(16)])
    m = features_matrix(world, [path], "concealment", gamma=vis, kind="metres")[0]
    assert m[-2] > 0 and m[-1] > 0  # part behind the ridge, part in sight
    assert person.path_cost(path) == pytest.approx(hidden * m[:-1].sum() + seen * m[-1])
    # The reference costmap is the same weights as a costmap holds them: capped at 3.
    per_metre = travel_cost(setup.true_costmap().layer("context").values)
    assert set(np.unique(per_metre).round(6)) == {1.0, 3.0}
    np.testing.assert_allclose(
        expressible_weights(weights), np.append(-np.ones(world.n_groups + 1), -MAX_COST_RATIO)
    )


def test_no_costmap_within_the_cap_plans_less_in_sight_than_the_reference(
    make_flat_world: Callable[..., World],
) -> None:
    world = _ridge_world(make_flat_world)
    vis = visibility(world, world.grid.cell_to_world(8, 0), exclusion_radius=0.0)
    start, goal = world.grid.cell_to_world(0, 6), world.grid.cell_to_world(15, 6)
    setup = SessionSetup(world, start, goal, "concealment", vis, person_concealment_weights(world))
    ref = path_metrics(
        world, plan_path(setup.true_costmap(), setup.start, setup.goal).cells, visible=vis.visible
    )
    shares = {}
    for ratio in (1.0, 1.5, 2.0, 2.5, 3.0):
        w = np.append(-np.ones(world.n_groups + 1), -ratio)
        other = SessionSetup(world, setup.start, setup.goal, "concealment", vis, w)
        cells = plan_path(other.true_costmap(), setup.start, setup.goal).cells
        shares[ratio] = path_metrics(world, cells, visible=vis.visible)["unconcealed_fraction"]
    assert min(shares.values()) >= ref["unconcealed_fraction"] - 1e-12
    assert shares[1.0] > ref["unconcealed_fraction"] + 0.05  # the shortest route is seen more
