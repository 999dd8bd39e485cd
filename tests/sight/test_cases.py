"""Small hand-made worlds with exact answers, for the sweep and both brute-force casters."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from backend.sight import Visibility, exact_visibility, visibility

Caster = Callable[..., Visibility]

CASTERS: dict[str, Caster] = {
    "sweep": lambda world, adversary, **kw: visibility(world, adversary, cache=None, **kw),
    "exact": exact_visibility,
    "sampled": lambda world, adversary, **kw: exact_visibility(world, adversary, step=0.25, **kw),
}


def group(world: Any, name: str) -> int:
    return world.group_names.index(name)  # type: ignore[no-any-return]


@pytest.fixture(params=sorted(CASTERS))
def cast(request: pytest.FixtureRequest) -> Caster:
    return CASTERS[request.param]


def at(world: Any, row: int, col: int) -> tuple[float, float]:
    """The [x, y] centre of a cell (the adversary is placed on cell centres)."""
    return world.grid.cell_to_world(row, col)  # type: ignore[no-any-return]


def test_flat_open_ground_is_all_visible(cast: Caster, make_flat_world: Callable[..., Any]) -> None:
    world = make_flat_world(12, 15)
    for eye, target in [(1.5, 1.0), (0.0, 0.0), (1.0, 3.0)]:
        vis = cast(world, at(world, 3, 9), eye_height=eye, target_height=target)
        assert vis.visible.dtype == np.bool_ and vis.visible.all()
        assert vis.gamma.shape == (12, 15, world.n_groups) and vis.gamma.dtype == np.uint8
        assert not vis.gamma.any()
        assert vis.visible_fraction == 1.0


def test_a_wall_hides_what_is_behind_it(cast: Caster, make_flat_world: Callable[..., Any]) -> None:
    # A 3 m wall across the whole map at column 6; the adversary stands at (4, 1).
    world = make_flat_world(
        9, 15, cells={"building": [(r, 6) for r in range(9)]}, heights={"building": 3.0}
    )
    vis = cast(world, at(world, 4, 1), exclusion_radius=2.0)
    assert vis.visible[:, :7].all()  # in front of the wall, and the wall's own cells
    assert not vis.visible[:, 7:].any()  # every line to these crosses the wall, below its top
    building = vis.gamma[..., group(world, "building")]
    assert building[:, 7:].all() and not building[:, :7].any()
    others = np.delete(vis.gamma, group(world, "building"), axis=2)
    assert not others.any()


def test_a_hill_hides_its_far_slope(cast: Caster, make_flat_world: Callable[..., Any]) -> None:
    # A grass ridge: flat to column 10, up 1.2 m per cell to 6 m at column 15, down to 0 at 20.
    cols = np.arange(30, dtype=np.float32)
    profile = np.clip(np.minimum(1.2 * (cols - 10), 1.2 * (20 - cols)), 0.0, None)
    world = make_flat_world(3, 30, elevation=np.tile(profile, (3, 1)))
    vis = cast(world, at(world, 1, 2))
    assert vis.visible[:, :16].all()  # up to the summit, the near slope faces the adversary
    assert not vis.visible[:, 16:].any()  # the far slope and the plain behind it
    grass = vis.gamma[..., group(world, "grass")]
    assert grass[:, 16:].all() and not grass[:, :16].any()  # hidden by grass beyond 10 m


def test_a_concealer_within_the_exclusion_radius_blocks_sight_but_not_gamma(
    cast: Caster, make_flat_world: Callable[..., Any]
) -> None:
    world = make_flat_world(
        5, 20, cells={"tree": [(r, 4) for r in range(5)]}, heights={"tree": 5.0}
    )
    near = cast(world, at(world, 2, 1), exclusion_radius=10.0)
    assert near.visible[:, :5].all() and not near.visible[:, 5:].any()
    assert not near.gamma.any()  # every tree cell is within 10 m of the adversary
    far = cast(world, at(world, 2, 1), exclusion_radius=2.0)
    np.testing.assert_array_equal(far.visible, near.visible)
    assert far.gamma[:, 5:, group(world, "tree")].all()


def test_gamma_counts_only_the_concealers_beyond_the_radius(
    cast: Caster, make_flat_world: Callable[..., Any]
) -> None:
    # A 2 m rock 3 m away and a 4 m tree 12 m away on the same line: only the tree counts.
    world = make_flat_world(
        1, 20, cells={"rock": [(0, 4)], "tree": [(0, 13)]}, heights={"rock": 2.0, "tree": 4.0}
    )
    vis = cast(world, at(world, 0, 1), exclusion_radius=10.0)
    assert vis.visible[0, :5].all() and not vis.visible[0, 5:].any()
    assert not vis.gamma[0, :, group(world, "rock")].any()
    np.testing.assert_array_equal(vis.gamma[0, :, group(world, "tree")], np.arange(20) > 13)


def test_from_a_roof_the_adversary_sees_over_a_wall(
    cast: Caster, make_flat_world: Callable[..., Any]
) -> None:
    # A 10 m building at columns 0-2, a 3 m wall at column 10.
    cells = {
        "building": [(r, c) for r in range(7) for c in range(3)],
        "rock": [(r, 10) for r in range(7)],
    }
    world = make_flat_world(7, 30, cells=cells, heights={"building": 10.0, "rock": 3.0})
    roof = cast(world, at(world, 3, 1))
    ground = cast(world, at(world, 3, 4))
    assert not ground.visible[3, 11:].any()  # from the ground the wall hides everything behind it
    assert not roof.visible[3, 11]  # from the roof, the wall's shadow right behind it
    assert roof.visible[3, 25:].all()  # but the roof looks over it to the far end
    # A target is the ground of its cell: the nearest building cell is seen (its own height
    # never hides it), the one behind it is hidden by it.
    assert ground.visible[3, 2] and not ground.visible[3, 1]


def test_the_adversary_cell_is_visible_even_boxed_in(
    cast: Caster, make_flat_world: Callable[..., Any]
) -> None:
    box = [(r, c) for r in range(3, 8) for c in range(3, 8) if max(abs(r - 5), abs(c - 5)) == 2]
    world = make_flat_world(11, 11, cells={"building": box}, heights={"building": 4.0})
    vis = cast(world, at(world, 5, 5), exclusion_radius=0.0)
    inside = np.zeros((11, 11), bool)
    inside[3:8, 3:8] = True
    np.testing.assert_array_equal(vis.visible, inside)  # the box's wall cells are seen from inside
    assert vis.gamma[~inside, group(world, "building")].all()
    assert not vis.gamma[5, 5].any()


def test_a_line_through_a_corner_passes_between_diagonal_neighbours(
    cast: Caster, make_flat_world: Callable[..., Any]
) -> None:
    # Walls at (1, 2) and (2, 1) touch at the corner the diagonal (0,0)->(3,3) passes through.
    world = make_flat_world(4, 4, cells={"building": [(1, 2), (2, 1)]}, heights={"building": 5.0})
    vis = cast(world, at(world, 0, 0))
    assert vis.visible[3, 3]
    assert not vis.visible[3, 2] and not vis.visible[2, 3]


def test_point_anywhere_in_a_cell_means_its_centre(make_flat_world: Callable[..., Any]) -> None:
    world = make_flat_world(6, 6, cells={"tree": [(2, 3)]}, heights={"tree": 4.0})
    a = visibility(world, [1.05, 4.95], cache=None)
    b = visibility(world, at(world, 1, 1), cache=None)
    np.testing.assert_array_equal(a.visible, b.visible)
    assert a.adversary == b.adversary == (1.5, 4.5)
    assert repr(a).startswith("Visibility(6 x 6, adversary [1.5, 4.5], visible ")


@pytest.mark.parametrize("caster", [visibility, exact_visibility])
def test_an_adversary_off_the_map_is_refused(
    caster: Caster, make_flat_world: Callable[..., Any]
) -> None:
    world = make_flat_world(8, 8)
    with pytest.raises(ValueError, match=r"adversary \[9, 2\] is off the map"):
        caster(world, [9.0, 2.0])


@pytest.mark.parametrize(
    ("field", "value"),
    [("eye_height", -1.0), ("target_height", float("nan")), ("exclusion_radius", -0.5)],
)
def test_bad_heights_and_radius_are_refused(
    field: str, value: float, make_flat_world: Callable[..., Any]
) -> None:
    world = make_flat_world(8, 8)
    with pytest.raises(ValueError, match=field):
        visibility(world, [2.0, 2.0], **{field: value})


def test_results_are_read_only(make_flat_world: Callable[..., Any]) -> None:
    vis = visibility(make_flat_world(4, 4), [1.0, 1.0], cache=None)
    with pytest.raises(ValueError):
        vis.visible[0, 0] = False


def test_distances_are_metres_on_a_coarser_grid(
    cast: Caster, make_flat_world: Callable[..., Any]
) -> None:
    # A tree 3 cells from the adversary: 3 m at 1 m per cell, 6 m at 2 m per cell.
    cells = {"tree": [(r, 4) for r in range(5)]}
    fine = make_flat_world(5, 12, cells=cells, heights={"tree": 5.0})
    coarse = make_flat_world(
        5, 12, cells=cells, heights={"tree": 5.0}, resolution=2.0, origin=(100.0, -50.0)
    )
    tree = group(fine, "tree")
    for world, concealed in ((fine, False), (coarse, True)):
        vis = cast(world, at(world, 2, 1), exclusion_radius=5.0)
        assert vis.visible[:, :5].all() and not vis.visible[:, 5:].any()
        assert (
            vis.gamma[:, 5:, tree].all() == concealed and vis.gamma[:, 5:, tree].any() == concealed
        )
    assert at(coarse, 2, 1) == (103.0, -45.0)
