"""The one coordinate convention (ROS map_server): origin lower-left, row 0 at the top."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.world import Grid


def test_docstring_example() -> None:
    g = Grid(height=4, width=8, resolution=0.5, origin=(10.0, 20.0))
    assert g.cell_to_world(0, 0) == (10.25, 21.75)
    assert g.world_to_cell(10.25, 21.75) == (0, 0)


def test_row_zero_is_the_top_and_the_last_row_the_bottom() -> None:
    g = Grid(height=3, width=2, resolution=1.0, origin=(0.0, 0.0))
    assert g.cell_to_world(0, 0) == (0.5, 2.5)  # top-left: largest y
    assert g.cell_to_world(2, 0) == (0.5, 0.5)  # bottom-left: next to the origin
    assert g.cell_to_world(2, 1) == (1.5, 0.5)
    assert g.world_to_cell(0.0, 0.0) == (2, 0)  # the origin is the lower-left corner
    assert g.world_to_cell(1.999, 2.999) == (0, 1)


def test_extent_and_contains() -> None:
    g = Grid(height=4, width=8, resolution=0.5, origin=(10.0, 20.0))
    assert g.extent == (10.0, 14.0, 20.0, 22.0)
    assert g.contains(10.0, 20.0)
    assert not g.contains(14.0, 21.0)  # the far edges are outside
    assert not g.contains(9.99, 21.0)


def test_cell_of_names_what_is_off_the_map() -> None:
    g = Grid(height=4, width=4)
    assert g.cell_of([0.5, 3.5], "start") == (0, 0)
    with pytest.raises(ValueError, match=r"goal \[5, 1\] is off the map"):
        g.cell_of([5.0, 1.0], "goal")
    with pytest.raises(ValueError, match="adversary must be two finite numbers"):
        g.cell_of([1.0, float("nan")], "adversary")
    with pytest.raises(ValueError, match="two finite numbers"):
        g.cell_of([1.0, 2.0, 3.0])


def test_arrays_convert_element_wise() -> None:
    g = Grid(height=5, width=6, resolution=2.0, origin=(-3.0, 4.0))
    cells = np.array([[0, 0], [4, 5], [2, 3]])
    points = g.cells_to_points(cells)
    assert points.shape == (3, 2)
    assert np.allclose(points[1], [-3.0 + 5.5 * 2.0, 4.0 + 0.5 * 2.0])
    assert np.array_equal(g.points_to_cells(points), cells)
    assert g.points_to_cells(points).dtype == np.int64


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"height": 0, "width": 3}, "at least one cell"),
        ({"height": 3, "width": 3, "resolution": 0.0}, "resolution"),
        ({"height": 3, "width": 3, "resolution": -1.0}, "resolution"),
        ({"height": 3, "width": 3, "origin": (0.0, float("inf"))}, "origin"),
    ],
)
def test_invalid_grids_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Grid(**kwargs)


grids = st.builds(
    Grid,
    height=st.integers(1, 500),
    width=st.integers(1, 500),
    resolution=st.sampled_from([0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 3.0]),
    origin=st.tuples(st.floats(-1e4, 1e4, allow_nan=False), st.floats(-1e4, 1e4, allow_nan=False)),
)


@given(grids, st.data())
def test_every_cell_centre_maps_back_to_its_cell(g: Grid, data: st.DataObject) -> None:
    r = data.draw(st.integers(0, g.height - 1))
    c = data.draw(st.integers(0, g.width - 1))
    x, y = g.cell_to_world(r, c)
    assert g.contains(x, y)
    assert g.world_to_cell(x, y) == (r, c)
    assert g.cell_of([x, y]) == (r, c)


@given(grids, st.data())
def test_any_point_on_the_map_lies_within_half_a_cell_of_its_cell_centre(
    g: Grid, data: st.DataObject
) -> None:
    x_min, x_max, y_min, y_max = g.extent
    fx = data.draw(st.floats(0.0, 0.999))
    fy = data.draw(st.floats(0.0, 0.999))
    x, y = x_min + fx * (x_max - x_min), y_min + fy * (y_max - y_min)
    r, c = g.world_to_cell(x, y)
    assert g.contains_cell(r, c)
    cx, cy = g.cell_to_world(r, c)
    tol = 0.5 * g.resolution * (1 + 1e-6) + 1e-9 * max(abs(x), abs(y), 1.0)
    assert abs(cx - x) <= tol and abs(cy - y) <= tol
