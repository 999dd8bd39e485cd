"""The terrain mesh and the object boxes: exact small cases, then properties."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.world import World
from viewer.objects import object_boxes
from viewer.terrain import SceneFrame, block_mean, decimation, ground_height, terrain_mesh


def test_decimation_keeps_every_cell_of_a_small_world_and_the_edges_of_a_big_one() -> None:
    assert decimation(8, 256).tolist() == list(range(8))
    big = decimation(1280, 256)
    assert big[0] == 0 and big[-1] == 1279
    assert len(big) <= 257
    assert np.all(np.diff(big) == 5) or np.all(np.diff(big)[:-1] == 5)


@given(length=st.integers(2, 3000), max_side=st.integers(2, 400))
def test_decimation_is_increasing_bounded_and_spans_the_axis(length: int, max_side: int) -> None:
    idx = decimation(length, max_side)
    assert idx[0] == 0 and idx[-1] == length - 1
    assert np.all(np.diff(idx) > 0)
    assert len(idx) <= max_side + 1


def test_block_mean_averages_the_cells_nearest_each_vertex() -> None:
    v = np.arange(16, dtype=np.float64).reshape(4, 4)
    rows = cols = np.array([0, 3])
    # Blocks split half-way: rows/cols [0, 2) and [2, 4).
    assert block_mean(v, rows, cols).tolist() == [[2.5, 4.5], [10.5, 12.5]]


@settings(max_examples=30, deadline=None)
@given(
    h=st.integers(2, 40),
    w=st.integers(2, 40),
    max_side=st.integers(2, 12),
    seed=st.integers(0, 2**16),
)
def test_block_mean_preserves_a_constant_and_stays_within_the_range(
    h: int, w: int, max_side: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    v = rng.uniform(-5, 5, (h, w))
    rows, cols = decimation(h, max_side), decimation(w, max_side)
    m = block_mean(v, rows, cols)
    assert m.shape == (len(rows), len(cols))
    assert m.min() >= v.min() - 1e-9 and m.max() <= v.max() + 1e-9
    assert np.allclose(block_mean(np.full((h, w), 3.25), rows, cols), 3.25)


def test_scene_frame_centres_the_map_and_puts_the_lowest_ground_at_zero(
    make_flat_world: Callable[..., World],
) -> None:
    world = make_flat_world(4, 6, origin=(100.0, 200.0)).replace(
        elevation=np.full((4, 6), 7.0, np.float32)
    )
    frame = SceneFrame.of(world)
    assert frame.centre == (103.0, 202.0)
    assert frame.base == 7.0
    assert frame.to_scene([[103.0, 202.0]], [7.0]).tolist() == [[0.0, 0.0, 0.0]]


def test_a_small_terrain_has_one_vertex_per_cell_coloured_and_raised_like_the_cell(
    make_flat_world: Callable[..., World],
) -> None:
    world = make_flat_world(3, 4, cells={"water": [(0, 0)]})
    elevation = np.zeros((3, 4), np.float32)
    elevation[2, 3] = 5.0
    world = world.replace(elevation=elevation)
    colors = np.zeros((3, 4, 3), np.uint8)
    colors[0, 0] = (10, 20, 200)
    frame = SceneFrame.of(world)
    mesh = terrain_mesh(world, colors, frame)
    assert mesh.vertices.shape == (12, 3)
    assert mesh.faces.shape == (2 * 2 * 3, 3)
    # Vertex 0 is cell (0, 0), the top-left: x = -1.5, y = +1.0 around the centre.
    assert mesh.vertices[0].tolist() == [-1.5, 1.0, 0.0]
    assert mesh.visual.vertex_attributes["color"][0].tolist() == [10, 20, 200, 255]
    # The last vertex is cell (2, 3), bottom-right, 5 m up.
    assert mesh.vertices[-1].tolist() == [1.5, -1.0, 5.0]
    # Every face looks up (+z) on flat ground.
    assert np.all(mesh.face_normals[:, 2] > 0)


def test_a_big_terrain_is_decimated_to_the_vertex_budget(
    make_flat_world: Callable[..., World],
) -> None:
    world = make_flat_world(600, 450)
    mesh = terrain_mesh(
        world, np.zeros((600, 450, 3), np.uint8), SceneFrame.of(world), max_side=100
    )
    assert mesh.vertices.shape[0] <= 101 * 101
    xs, ys = mesh.vertices[:, 0], mesh.vertices[:, 1]
    # The mesh spans the map from the first to the last cell centre.
    assert (xs.min(), xs.max()) == (-224.5, 224.5)
    assert (ys.min(), ys.max()) == (-299.5, 299.5)


def test_terrain_colours_of_another_size_are_refused(make_flat_world: Callable[..., World]) -> None:
    world = make_flat_world(4, 4)
    with pytest.raises(ValueError, match="same world"):
        terrain_mesh(world, np.zeros((3, 4, 3), np.uint8), SceneFrame.of(world))


def test_ground_height_reads_the_cell_under_each_point(
    make_flat_world: Callable[..., World],
) -> None:
    elevation = np.arange(12, dtype=np.float32).reshape(3, 4)
    world = make_flat_world(3, 4).replace(elevation=elevation)
    # (0.5, 2.5) is cell (0, 0); (3.5, 0.5) is cell (2, 3).
    assert ground_height(world, [[0.5, 2.5], [3.5, 0.5]]).tolist() == [0.0, 11.0]


PALETTE_7 = np.array(
    [
        [0, 200, 0],
        [0, 90, 0],
        [150, 60, 40],
        [0, 0, 255],
        [230, 220, 150],
        [120, 120, 120],
        [60, 60, 60],
    ],
    np.uint8,
)


def test_each_tall_cell_of_a_small_world_is_a_box_of_its_height_and_colour(
    make_flat_world: Callable[..., World],
) -> None:
    world = make_flat_world(
        4,
        4,
        cells={"tree": [(0, 0)], "building": [(3, 2)]},
        heights={"tree": 6.0, "building": 12.0},
    )
    boxes = object_boxes(world, PALETTE_7, SceneFrame.of(world))
    assert len(boxes) == 2
    order = np.argsort(boxes.sizes[:, 2])
    assert boxes.sizes[order].tolist() == [[1.0, 1.0, 6.0], [1.0, 1.0, 12.0]]
    assert boxes.centres[order].tolist() == [[-1.5, 1.5, 0.0], [0.5, -1.5, 0.0]]
    assert boxes.colors[order].tolist() == [[0, 90, 0], [150, 60, 40]]


def test_a_flat_world_has_no_boxes(make_flat_world: Callable[..., World]) -> None:
    world = make_flat_world(5, 5)
    assert len(object_boxes(world, PALETTE_7, SceneFrame.of(world))) == 0


def test_blocks_merge_cells_keeping_their_area_height_and_main_class(
    make_flat_world: Callable[..., World],
) -> None:
    # A 4 x 4 world in 2 x 2 blocks: the top-left block has 3 trees and 1 building.
    world = make_flat_world(
        4,
        4,
        cells={"tree": [(0, 0), (0, 1), (1, 0)], "building": [(1, 1)]},
        heights={"tree": 4.0, "building": 8.0},
    )
    boxes = object_boxes(world, PALETTE_7, SceneFrame.of(world), max_side=2)
    assert len(boxes) == 1
    assert boxes.sizes[0].tolist() == [2.0, 2.0, 5.0]  # area of 4 cells, mean height 5 m
    assert boxes.colors[0].tolist() == [0, 90, 0]  # trees cover most of it
    assert boxes.centres[0].tolist() == [-1.0, 1.0, 0.0]  # the middle of the block


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**16), size=st.integers(2, 60), max_side=st.integers(1, 20))
def test_boxes_are_bounded_and_keep_the_total_tall_area(
    seed: int, size: int, max_side: int
) -> None:
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, 2, (size, size)).astype(np.uint8)
    heights = np.where(labels == 1, rng.uniform(0.5, 20, (size, size)), 0).astype(np.float32)
    world = World(classes=("grass", "tree"), labels=labels, object_height=heights)
    boxes = object_boxes(world, PALETTE_7[:2], SceneFrame.of(world), max_side=max_side)
    assert len(boxes) <= max_side**2
    tall = int((heights > 0).sum())
    assert np.isclose(float((boxes.sizes[:, 0] * boxes.sizes[:, 1]).sum()), tall, rtol=1e-4)
    if tall:
        assert boxes.sizes[:, 2].max() <= heights.max() + 1e-4
        assert boxes.sizes[:, 2].min() >= heights[heights > 0].min() - 1e-4


def test_normals_of_a_slope_lean_away_from_the_rise(make_flat_world: Callable[..., World]) -> None:
    # Ground rising 1 m per column eastwards: every normal is (-1, 0, 1) / sqrt(2).
    elevation = np.tile(np.arange(6, dtype=np.float32), (5, 1))
    world = make_flat_world(5, 6).replace(elevation=elevation)
    mesh = terrain_mesh(world, np.zeros((5, 6, 3), np.uint8), SceneFrame.of(world))
    assert np.allclose(mesh.vertex_normals, [-(0.5**0.5), 0.0, 0.5**0.5])
    # Flat ground looks straight up.
    flat = make_flat_world(5, 6)
    mesh = terrain_mesh(flat, np.zeros((5, 6, 3), np.uint8), SceneFrame.of(flat))
    assert np.allclose(mesh.vertex_normals, [0.0, 0.0, 1.0])
