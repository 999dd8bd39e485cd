"""build_costmap: the layer stack, mission contexts, and where a robot may start or stop."""

from __future__ import annotations

import numpy as np
import pytest

from backend.planning import (
    CONTEXTS,
    INSCRIBED,
    LETHAL,
    Costmap,
    InflationParams,
    PlanningError,
    build_costmap,
    concealment_cost,
    inflation_values,
    mission_context,
    obstacle_distance,
    to_nav2_values,
    traversability_cost,
)


def hiding_gamma(world, group: str, cells) -> np.ndarray:
    gamma = np.zeros((*world.shape, world.n_groups), np.uint8)
    for r, c in cells:
        gamma[r, c, world.group_names.index(group)] = 1
    return gamma


def test_costmap_is_the_maximum_of_context_lethal_and_inflation(make_flat_world, weights) -> None:
    world = make_flat_world(
        16, 16, cells={"building": [(8, 8)], "road": [(0, c) for c in range(16)]}
    )
    cm = build_costmap(world, traversability=weights)
    assert [layer.name for layer in cm.layers] == ["context", "lethal", "inflation"]
    assert [layer.combine for layer in cm.layers] == ["overwrite", "maximum", "maximum"]
    context = to_nav2_values(traversability_cost(world, weights))
    inflation = inflation_values(obstacle_distance(world.lethal_mask, 1.0), InflationParams())
    np.testing.assert_array_equal(cm.values, np.maximum(context, inflation))
    assert cm.values[8, 8] == LETHAL
    assert cm.values[0, 0] == 0  # road, far from the building
    assert cm.values[5, 5] == context[5, 5] == 50  # grass: rint(252 * 0.2)
    assert cm.values[8, 9] == 99  # d = 1 m: floor(252 exp(-3 * 0.31))
    assert cm.context == (1.0, 0.0)


def test_contexts_blend_traversability_and_concealment(make_flat_world, weights) -> None:
    world = make_flat_world(4, 4, cells={"road": [(0, 0), (0, 1)]}, lethal=())
    gamma = hiding_gamma(world, "road", [(0, 1), (3, 3)])
    c_t = traversability_cost(world, weights)
    c_c = concealment_cost(world, gamma, weights)
    for name, (a_t, a_c) in CONTEXTS.items():
        cm = build_costmap(
            world, traversability=weights, concealment=weights, gamma=gamma, context=name
        )
        np.testing.assert_array_equal(cm.values, to_nav2_values(a_t * c_t + a_c * c_c))
    cm = build_costmap(
        world, traversability=weights, concealment=weights, gamma=gamma, context=(0.5, 0.5)
    )
    # road cell (0,1): trav 0, conc 0 -> 0; grass (3,3): trav 0.2, conc 0 -> 0.1; grass (2,2): 0.6
    assert (cm.values[0, 1], cm.values[3, 3], cm.values[2, 2]) == (0, 25, 151)


def test_context_pairs_above_one_are_scaled_to_sum_one(make_flat_world, weights) -> None:
    world = make_flat_world(4, 4, lethal=())
    gamma = hiding_gamma(world, "road", [])
    one = build_costmap(
        world, traversability=weights, concealment=weights, gamma=gamma, context=(2, 2)
    )
    half = build_costmap(
        world, traversability=weights, concealment=weights, gamma=gamma, context="balance"
    )
    np.testing.assert_array_equal(one.values, half.values)
    low = build_costmap(world, traversability=weights, context=(0.5, 0.0))
    assert low.values[1, 1] == 25  # 0.5 * 0.2: a lighter terrain preference


def test_default_context_follows_the_layers_given(make_flat_world, weights) -> None:
    world = make_flat_world(4, 4)
    gamma = hiding_gamma(world, "road", [])
    assert build_costmap(world, traversability=weights).context == (1.0, 0.0)
    assert build_costmap(world, concealment=weights, gamma=gamma).context == (0.0, 1.0)
    assert build_costmap(
        world, traversability=weights, concealment=weights, gamma=gamma
    ).context == (0.5, 0.5)
    bare = build_costmap(world)
    assert bare.context == (0.0, 0.0) and (bare.values[~world.lethal_mask] <= 252).all()


def test_missing_layers_and_bad_contexts_are_refused(make_flat_world, weights) -> None:
    world = make_flat_world(4, 4)
    with pytest.raises(ValueError, match="no concealment weights"):
        build_costmap(world, traversability=weights, context="balance")
    with pytest.raises(ValueError, match="adversary"):
        build_costmap(world, concealment=weights)
    with pytest.raises(ValueError, match="Unknown mission context 'sneak'"):
        mission_context("sneak")
    with pytest.raises(ValueError, match="two factors"):
        mission_context((-1, 0.5))


def test_check_point_names_which_point_where_and_why(make_flat_world, weights) -> None:
    world = make_flat_world(
        32, 32, cells={"building": [(10, 10)]}, resolution=0.25, origin=(100.0, 200.0)
    )
    cm = build_costmap(world, traversability=weights)
    x, y = world.grid.cell_to_world(10, 10)
    with pytest.raises(
        PlanningError, match=r"start \[102\.625, 205\.375\] .*inside an obstacle \(building\)"
    ):
        cm.check_point([x, y], "start")
    x, y = world.grid.cell_to_world(10, 12)  # 0.5 m from it
    assert cm.values[10, 12] == INSCRIBED
    with pytest.raises(
        PlanningError, match=r"goal \[103\.125, 205\.375\] .*inscribed radius \(0\.69 m\)"
    ):
        cm.check_point([x, y], "goal")
    with pytest.raises(PlanningError, match=r"goal \[0, 0\] is off the map"):
        cm.check_point([0.0, 0.0], "goal")
    x, y = world.grid.cell_to_world(20, 20)
    assert cm.check_point([x, y], "start") == (20, 20)


def test_costmap_from_values_and_stats() -> None:
    from backend.world import Grid

    cm = Costmap.from_values(np.array([[0, 10, 253], [254, 255, 252]], np.uint8), Grid(2, 3))
    s = cm.stats()
    assert (s["free"], s["graded"], s["inscribed"], s["lethal"], s["unknown"]) == (1, 2, 1, 1, 1)
    with pytest.raises(PlanningError, match="unknown cell"):
        cm.check_point(cm.grid.cell_to_world(1, 1), "goal")
    with pytest.raises(PlanningError, match="inside an obstacle;"):
        cm.check_point(cm.grid.cell_to_world(1, 0), "start")
    with pytest.raises(ValueError, match="0..255"):
        Costmap.from_values(np.array([[300]]), Grid(1, 1))
