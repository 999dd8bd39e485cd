"""Invariants of line of sight, checked on random small worlds (hypothesis)."""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.sight import Observer, SightParams, exact_cells, exact_visibility, visibility
from backend.sight.viewshed import sweep
from backend.world import World

CLASSES = ("grass", "tree", "building", "rock")
GROUPS = {"tree": ("tree",), "building": ("building",), "rock": ("rock",)}

# Heights on a lattice with odd offsets, so that no object top lands exactly on a sight line
# (an exact tie, which the two casters' arithmetic may break differently).
object_heights = st.integers(0, 30).map(lambda k: 0.0 if k == 0 else 0.0371 + 0.2113 * k)
ground_heights = st.integers(0, 12).map(lambda k: 0.1931 * k)


@st.composite
def worlds(draw: Any, flat: bool = False, max_side: int = 12) -> World:
    h = draw(st.integers(2, max_side))
    w = draw(st.integers(2, max_side))
    labels = np.array(
        draw(st.lists(st.integers(0, len(CLASSES) - 1), min_size=h * w, max_size=h * w)), np.uint8
    ).reshape(h, w)
    heights = np.array(draw(st.lists(object_heights, min_size=h * w, max_size=h * w)), np.float32)
    heights = np.where(labels.ravel() == 0, 0.0, heights).reshape(h, w)
    if flat:
        elevation = np.zeros((h, w), np.float32)
    else:
        elevation = np.array(
            draw(st.lists(ground_heights, min_size=h * w, max_size=h * w)), np.float32
        ).reshape(h, w)
    return World(
        classes=CLASSES, labels=labels, elevation=elevation, object_height=heights, groups=GROUPS
    )


def cell(world: World, draw: Any) -> tuple[int, int]:
    return (draw(st.integers(0, world.height - 1)), draw(st.integers(0, world.width - 1)))


@settings(max_examples=150, deadline=None)
@given(data=st.data(), height=st.sampled_from([0.5, 1.0, 1.7]))
def test_on_flat_ground_with_equal_heights_sight_is_symmetric(data: Any, height: float) -> None:
    world = data.draw(worlds(flat=True))
    a, b = cell(world, data.draw), cell(world, data.draw)
    # Both ends on open ground: then each end's eye is the other's target.
    grass = world.object_height.copy()
    grass[a], grass[b] = 0.0, 0.0
    world = world.replace(object_height=grass)
    pa, pb = world.grid.cell_to_world(*a), world.grid.cell_to_world(*b)
    kw = {"eye_height": height, "target_height": height}
    for step in (None, 0.25):
        ab, _ = exact_cells(world, pa, [b], step=step, **kw)
        ba, _ = exact_cells(world, pb, [a], step=step, **kw)
        assert ab[0] == ba[0]


@settings(max_examples=120, deadline=None)
@given(data=st.data(), eye=st.sampled_from([0.0, 1.5, 4.0]), radius=st.sampled_from([0.0, 2.5]))
def test_the_sweep_is_exact_along_rows_columns_and_diagonals(
    data: Any, eye: float, radius: float
) -> None:
    world = data.draw(worlds())
    a = cell(world, data.draw)
    point = world.grid.cell_to_world(*a)
    vis = visibility(world, point, eye_height=eye, exclusion_radius=radius, cache=None)
    rows, cols = np.mgrid[0 : world.height, 0 : world.width]
    dr, dc = rows - a[0], cols - a[1]
    on_line = (dr == 0) | (dc == 0) | (np.abs(dr) == np.abs(dc))
    targets = np.stack([rows[on_line], cols[on_line]], axis=1)
    exact, gamma = exact_cells(world, point, targets, eye_height=eye, exclusion_radius=radius)
    np.testing.assert_array_equal(vis.visible[on_line], exact)
    np.testing.assert_array_equal(vis.gamma[on_line], gamma)


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_gamma_only_where_hidden_and_the_adversary_sees_itself(data: Any) -> None:
    world = data.draw(worlds())
    a = cell(world, data.draw)
    point = world.grid.cell_to_world(*a)
    for vis in (visibility(world, point, cache=None), exact_visibility(world, point)):
        assert not vis.gamma[vis.visible].any()
        assert vis.visible[a] and not vis.gamma[a].any()


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_looking_from_higher_never_hides_a_cell(data: Any) -> None:
    world = data.draw(worlds())
    point = world.grid.cell_to_world(*cell(world, data.draw))
    low = visibility(world, point, eye_height=1.5, cache=None)
    high = visibility(world, point, eye_height=3.5, cache=None)
    assert not (low.visible & ~high.visible).any()


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_a_taller_object_never_reveals_a_cell(data: Any) -> None:
    world = data.draw(worlds())
    a, grow = cell(world, data.draw), cell(world, data.draw)
    point = world.grid.cell_to_world(*a)
    taller = world.object_height.copy()
    taller[grow] += 2.1137
    before = visibility(world, point, cache=None)
    after = visibility(world.replace(object_height=taller), point, cache=None)
    if grow != a:  # raising the adversary's own cell raises its eye instead
        assert not (after.visible & ~before.visible).any()


@settings(max_examples=80, deadline=None)
@given(
    h=st.integers(1, 40),
    w=st.integers(1, 40),
    data=st.data(),
    rule=st.sampled_from(["nearest", "every"]),
)
def test_every_cell_is_judged_by_some_ray(h: int, w: int, data: Any, rule: str) -> None:
    # Walled in by its 8 neighbours, taller than its eye, the adversary sees only them: a cell
    # no ray judged would wrongly stay visible.
    ar, ac = data.draw(st.integers(0, h - 1)), data.draw(st.integers(0, w - 1))
    labels = np.zeros((h, w), np.uint8)
    labels[max(ar - 1, 0) : ar + 2, max(ac - 1, 0) : ac + 2] = CLASSES.index("building")
    labels[ar, ac] = 0
    world = World(
        classes=CLASSES, labels=labels, object_height=np.where(labels > 0, 5.0, 0.0), groups=GROUPS
    )
    obs = Observer.place(world, world.grid.cell_to_world(ar, ac), SightParams())
    visible, gamma = sweep(world, obs, rule=rule)  # type: ignore[arg-type]
    ring = labels > 0
    outside = ~ring
    outside[ar, ac] = False
    assert visible[ar, ac] and not visible[outside].any()
    if rule == "nearest":  # (the every-ray rule may also hide a wall cell seen past a corner)
        assert visible[ring].all()
    assert not gamma.any()  # the walls are within the exclusion radius
