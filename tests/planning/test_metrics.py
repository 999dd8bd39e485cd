"""Path metrics on hand-made paths, and the Modified Hausdorff Distance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from backend.planning import build_costmap, modified_hausdorff, path_metrics, travel_cost

SQRT2 = math.sqrt(2.0)


def test_length_and_cost_of_a_hand_made_path(make_flat_world) -> None:
    world = make_flat_world(8, 8, resolution=0.5, lethal=())
    cm = build_costmap(world)  # obstacle-free, all cells value 0: 1 per metre
    cells = np.array([[0, 0], [0, 1], [1, 2], [2, 3]])
    m = path_metrics(world, cells, costmap=cm)
    assert m["length_m"] == pytest.approx(0.5 * (1 + 2 * SQRT2))
    assert m["cost"] == pytest.approx(m["length_m"])
    assert m["failure"] is None and m["min_clearance_m"] is None and m["n_cells"] == 4
    assert m["unconcealed_fraction"] is None


def test_unconcealed_fraction_is_the_visible_share_of_length(make_flat_world) -> None:
    world = make_flat_world(4, 4)
    visible = np.zeros((4, 4), bool)
    visible[0, 2] = True
    cells = np.array([[0, 0], [0, 1], [0, 2]])
    # half of each step lies in each of its cells: (0,2) holds 0.5 m of 2 m
    assert path_metrics(world, cells, visible=visible)["unconcealed_fraction"] == pytest.approx(
        0.25
    )
    visible[0, 1] = True
    assert path_metrics(world, cells, visible=visible)["unconcealed_fraction"] == pytest.approx(
        0.75
    )
    expected = np.full((4, 4), 0.5, np.float32)
    assert path_metrics(world, cells, visible=expected)["unconcealed_fraction"] == pytest.approx(
        0.5
    )
    assert path_metrics(world, [[0, 1]], visible=visible)["unconcealed_fraction"] == 1.0


def test_failures(make_flat_world) -> None:
    world = make_flat_world(16, 16, cells={"building": [(8, 8)]}, resolution=0.25)
    cm = build_costmap(world)
    assert path_metrics(world, None)["failure"] == "no path"
    assert path_metrics(world, np.zeros((0, 2), int))["failure"] == "no path"
    through = np.array([[8, 6], [8, 7], [8, 8], [8, 9]])
    m = path_metrics(world, through, costmap=cm)
    assert m["failure"] == "through lethal" and m["cost"] is None and m["min_clearance_m"] == 0.0
    assert path_metrics(world, through)["failure"] == "through lethal"
    grazing = np.array([[7, 5], [7, 6], [7, 7]])  # (7,7) is 0.35 m from the building
    m = path_metrics(world, grazing, costmap=cm)
    assert m["failure"] == "through inscribed"
    assert m["min_clearance_m"] == pytest.approx(0.25 * SQRT2)
    clear = np.array([[0, 0], [0, 1]])
    assert path_metrics(world, clear, costmap=cm)["failure"] is None


def test_min_clearance_is_the_nearest_obstacle_distance(make_flat_world) -> None:
    world = make_flat_world(8, 8, cells={"building": [(4, 4)]}, resolution=2.0)
    cells = np.array([[0, c] for c in range(8)])
    assert path_metrics(world, cells)["min_clearance_m"] == pytest.approx(8.0)


def test_bad_paths_are_refused(make_flat_world) -> None:
    world = make_flat_world(4, 4)
    with pytest.raises(ValueError, match=r"jumps from cell \(0, 0\) to \(0, 2\)"):
        path_metrics(world, [[0, 0], [0, 2]])
    with pytest.raises(ValueError, match=r"\(row 4, col 0\) is off"):
        path_metrics(world, [[3, 0], [4, 0]])
    with pytest.raises(ValueError, match="visible has shape"):
        path_metrics(world, [[0, 0]], visible=np.zeros((2, 2), bool))


def test_metrics_cost_matches_travel_cost(make_flat_world) -> None:
    world = make_flat_world(8, 8, cells={"water": [(0, 1)]})
    cm = build_costmap(world, traversability={g: float(i) for i, g in enumerate(world.group_names)})
    cells = np.array([[0, 0], [0, 1], [1, 2]])
    c = travel_cost(cm.values)
    want = 0.5 * (c[0, 0] + c[0, 1]) + SQRT2 * 0.5 * (c[0, 1] + c[1, 2])
    assert path_metrics(world, cells, costmap=cm)["cost"] == pytest.approx(want)


def test_modified_hausdorff_hand_made() -> None:
    a = [[0, 0], [0, 1]]
    b = [[1, 0], [1, 1], [1, 2]]
    # a -> b: 1, 1 (mean 1); b -> a: 1, 1, sqrt 2 (mean (2 + sqrt 2) / 3)
    assert modified_hausdorff(a, b) == pytest.approx((2 + SQRT2) / 3)
    assert modified_hausdorff(a, b, resolution=0.5) == pytest.approx(0.5 * (2 + SQRT2) / 3)
    assert modified_hausdorff(a, a) == 0.0
    with pytest.raises(ValueError, match="non-empty"):
        modified_hausdorff(a, np.zeros((0, 2)))


points = arrays(np.float64, st.tuples(st.integers(1, 12), st.just(2)), elements=st.floats(-50, 50))


@settings(max_examples=50)
@given(points, points)
def test_modified_hausdorff_properties(a, b) -> None:
    d = modified_hausdorff(a, b)
    assert d >= 0
    assert d == pytest.approx(modified_hausdorff(b, a))
    pair = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    hausdorff = max(pair.min(axis=1).max(), pair.min(axis=0).max())
    assert d <= hausdorff + 1e-9
    assert d == pytest.approx(max(pair.min(axis=1).mean(), pair.min(axis=0).mean()))
