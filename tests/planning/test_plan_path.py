"""plan_path over a costmap: metres in and out, obstacles kept at a distance, clear refusals."""

from __future__ import annotations

import numpy as np
import pytest

from backend.planning import (
    PlanningError,
    build_costmap,
    path_metrics,
    plan_cells,
    plan_path,
    travel_cost,
)


@pytest.fixture
def walled(make_flat_world, weights):
    # a building wall across rows 0..11 of column 8 at 0.5 m per cell, a gap below
    world = make_flat_world(
        16, 16, cells={"building": [(r, 8) for r in range(12)]}, resolution=0.5, origin=(-4.0, 10.0)
    )
    return world, build_costmap(world, traversability=weights)


def test_plan_path_is_plan_cells_on_the_travel_cost(walled) -> None:
    world, cm = walled
    start = world.grid.cell_to_world(1, 1)
    goal = world.grid.cell_to_world(1, 14)
    path = plan_path(cm, start, goal)
    cells, cost = plan_cells(travel_cost(cm.values), (1, 1), (1, 14), resolution=0.5)
    np.testing.assert_array_equal(path.cells, cells)
    assert path.cost == pytest.approx(cost, rel=1e-12)
    np.testing.assert_allclose(path.points, world.grid.cells_to_points(cells))
    np.testing.assert_allclose(path.points[0], start)
    np.testing.assert_allclose(path.points[-1], goal)
    assert path.planning_ms >= 0
    # it goes round the wall's end, never through inscribed or lethal cells
    assert path.cells[:, 0].max() >= 12
    m = path_metrics(world, path.cells, costmap=cm)
    assert m["failure"] is None
    assert m["min_clearance_m"] > cm.inflation.inscribed_radius
    assert m["length_m"] == pytest.approx(path.length_m)
    assert m["cost"] == pytest.approx(path.cost, rel=1e-12)


def test_start_equal_to_goal_is_a_one_cell_path(walled) -> None:
    world, cm = walled
    p = world.grid.cell_to_world(3, 3)
    path = plan_path(cm, p, p)
    assert path.cells.tolist() == [[3, 3]] and path.cost == 0.0 and path.length_m == 0.0


@pytest.mark.parametrize(
    ("start_cell", "goal_cell", "message"),
    [
        ((5, 8), (1, 14), r"start \[0\.25, 15\.25\] .*inside an obstacle \(building\)"),
        ((1, 1), (5, 9), r"goal \[0\.75, 15\.25\] .*within the robot's inscribed radius"),
    ],
)
def test_bad_starts_and_goals_name_which_where_and_why(
    walled, start_cell, goal_cell, message
) -> None:
    world, cm = walled
    with pytest.raises(PlanningError, match=message):
        plan_path(cm, world.grid.cell_to_world(*start_cell), world.grid.cell_to_world(*goal_cell))


def test_off_the_map_and_unreachable(make_flat_world, weights) -> None:
    wall = [(r, 8) for r in range(16)]
    world = make_flat_world(16, 16, cells={"building": wall})
    cm = build_costmap(world, traversability=weights)
    with pytest.raises(PlanningError, match=r"start \[-3, 2\] is off the map"):
        plan_path(cm, [-3.0, 2.0], [14.5, 2.5])
    with pytest.raises(
        PlanningError, match=r"goal \[14\.5, 2\.5\] is unreachable from the start \[1\.5, 2\.5\]"
    ):
        plan_path(cm, [1.5, 2.5], [14.5, 2.5])


def test_cheap_terrain_attracts_the_path(make_flat_world, weights) -> None:
    # a road detour along the bottom row is cheaper than the straight grass line
    road = [(3, c) for c in range(16)] + [(r, 0) for r in range(4)] + [(r, 15) for r in range(4)]
    world = make_flat_world(4, 16, cells={"road": road}, lethal=())
    cm = build_costmap(world, traversability={**weights, "grass": -1.0})
    path = plan_path(cm, world.grid.cell_to_world(0, 0), world.grid.cell_to_world(0, 15))
    assert world.labels[path.cells[:, 0], path.cells[:, 1]].tolist() == [
        world.class_index("road")
    ] * len(path.cells)
    straight = plan_path(
        build_costmap(world), world.grid.cell_to_world(0, 0), world.grid.cell_to_world(0, 15)
    )
    assert straight.cells[:, 0].tolist() == [0] * 16


def test_demo_world_paths_avoid_obstacles(demo_world_256) -> None:
    world = demo_world_256
    rng = np.random.default_rng(5)
    weights = rng.normal(size=world.n_groups)
    cm = build_costmap(world, traversability=weights)
    passable = np.argwhere(cm.values <= 252)
    planned = 0
    for _ in range(5):
        s, g = passable[rng.choice(len(passable), 2, replace=False)]
        try:
            path = plan_path(cm, world.grid.cell_to_world(*s), world.grid.cell_to_world(*g))
        except PlanningError as exc:
            assert "unreachable" in str(exc)
            continue
        m = path_metrics(world, path.cells, costmap=cm)
        assert m["failure"] is None and m["min_clearance_m"] > 0.69
        assert m["cost"] == pytest.approx(path.cost, rel=1e-9)
        planned += 1
    assert planned >= 3


def test_each_context_plans_its_own_optimum_on_the_demo_world(demo_world_64) -> None:
    from backend.sight import visibility

    world = demo_world_64
    trav = {"tree_bush": 0.2, "building_sidewalk_wall_fence": -0.4, "water": -1.0, "sand": 0.1,
            "rock": -0.3, "grass": 0.5, "road": 1.0}  # fmt: skip
    conc = {"tree_bush": 1.0, "building_sidewalk_wall_fence": 0.8, "water": -1.0, "sand": -0.5,
            "rock": 0.3, "grass": -0.6, "road": -0.8}  # fmt: skip
    vis = visibility(world, [32.0, 32.0])
    maps = {
        ctx: build_costmap(
            world, traversability=trav, concealment=conc, gamma=vis.gamma, context=ctx
        )
        for ctx in ("traverse", "balance", "conceal")
    }
    for start, goal in [([2, 2], [62, 62]), ([2, 62], [62, 2]), ([2, 32], [62, 32])]:
        paths = {ctx: plan_path(cm, start, goal) for ctx, cm in maps.items()}
        for ctx, cm in maps.items():
            # the path planned for a context is the cheapest of all three on its costmap
            costs = {
                other: path_metrics(world, p.cells, costmap=cm)["cost"]
                for other, p in paths.items()
            }
            assert costs[ctx] == pytest.approx(paths[ctx].cost, rel=1e-9)
            assert all(costs[ctx] <= c * (1 + 1e-12) for c in costs.values())
            m = path_metrics(world, paths[ctx].cells, costmap=cm, visible=vis.visible)
            assert m["failure"] is None and 0.0 <= m["unconcealed_fraction"] <= 1.0
