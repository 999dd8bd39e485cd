"""Expected visibility over weighted adversary positions."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from backend.sight import VisibilityCache, expected_visibility, visibility


@pytest.fixture
def world(make_flat_world: Callable[..., Any]) -> Any:
    # A 4 m wall across column 6 splits the map in two halves.
    return make_flat_world(
        10, 13, cells={"building": [(r, 6) for r in range(10)]}, heights={"building": 4.0}
    )


def test_two_sides_of_a_wall_weighted(world: Any) -> None:
    west, east = world.grid.cell_to_world(5, 1), world.grid.cell_to_world(5, 11)
    ev = expected_visibility(world, [(west, 3.0), (east, 1.0)], exclusion_radius=2.0)
    assert ev.is_expected and ev.visible.dtype == np.float32 and ev.gamma.dtype == np.float32
    np.testing.assert_allclose(ev.visible[:, :6], 0.75)  # only the west adversary sees these
    np.testing.assert_allclose(ev.visible[:, 7:], 0.25)
    np.testing.assert_allclose(ev.visible[:, 6], 1.0)  # the wall itself is seen from both sides
    wall = world.group_names.index("building")
    np.testing.assert_allclose(ev.gamma[:, :6, wall], 0.25)
    np.testing.assert_allclose(ev.gamma[:, 7:, wall], 0.75)
    assert ev.weights == (0.75, 0.25)
    assert ev.adversaries == (west, east)
    assert ev.adversary == pytest.approx((0.75 * west[0] + 0.25 * east[0], west[1]))
    assert ev.visible_fraction == pytest.approx(np.mean(ev.visible))
    assert repr(ev).startswith("Visibility(10 x 13, 2 weighted positions, visible ")


def test_weights_are_normalised_and_positions_in_one_cell_merge(world: Any) -> None:
    cache = VisibilityCache()
    a, b = [1.2, 4.7], [11.5, 2.5]
    one = expected_visibility(world, [(a, 1.0), (b, 1.0)], cache=cache)
    scaled = expected_visibility(world, [(b, 50.0), (a, 50.0)], cache=cache)
    split = expected_visibility(world, [(a, 0.25), ([1.9, 4.1], 0.25), (b, 0.5)], cache=cache)
    np.testing.assert_allclose(one.visible, scaled.visible)
    np.testing.assert_allclose(one.visible, split.visible)
    np.testing.assert_allclose(one.gamma, split.gamma)
    assert cache.misses == 2  # two cells, each computed once


def test_a_single_position_is_the_plain_visibility_as_probabilities(world: Any) -> None:
    p = [3.5, 3.5]
    ev = expected_visibility(world, [(p, 2.0)], eye_height=2.0, cache=None)
    vis = visibility(world, p, eye_height=2.0, cache=None)
    np.testing.assert_array_equal(ev.visible, vis.visible.astype(np.float32))
    np.testing.assert_array_equal(ev.gamma, vis.gamma.astype(np.float32))
    assert ev.eye_height == 2.0


@pytest.mark.parametrize(
    ("adversaries", "message"),
    [
        ([], "at least one"),
        ([([1.0, 1.0], 0.0)], r"weight of adversary #1 must be a positive"),
        ([([1.0, 1.0], 1.0), ([2.0, 2.0], -2.0)], r"weight of adversary #2 must be a positive"),
        ([([1.0, 1.0], float("nan"))], r"adversary #1 must be a positive finite"),
        ([([1.0, 1.0], "heavy")], r"adversary #1 must be a number"),
        ([([1.0, 1.0], 1.0), ([40.0, 2.0], 1.0)], r"adversary #2 \[40, 2\] is off the map"),
        ([[1.0, 1.0]], r"Adversary #1 must be a pair \(\[x, y\], weight\)"),
        ([([1.0, 1.0, 1.0], 1.0)], r"adversary #1 must be two finite numbers"),
    ],
)
def test_bad_positions_or_weights_are_refused(world: Any, adversaries: Any, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        expected_visibility(world, adversaries, cache=None)
