"""The demo world: deterministic, complete (all 25 thesis classes), drivable, plausible."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from backend.world import DEFAULT_CLASSES, DEFAULT_GROUPS, DEFAULT_LETHAL, THESIS_CLASSES, World
from backend.world.demo import demo_world


def _same(a: World, b: World) -> bool:
    return (
        a.classes == b.classes
        and np.array_equal(a.labels, b.labels)
        and np.array_equal(a.elevation, b.elevation)
        and np.array_equal(a.object_height, b.object_height)
        and a.groups == b.groups
        and a.lethal == b.lethal
    )


def test_same_seed_and_size_give_the_identical_world(demo_world_64: World) -> None:
    again = demo_world(seed=1, size=64)
    assert _same(demo_world_64, again)
    assert demo_world_64.fingerprint == again.fingerprint


def test_a_different_seed_gives_a_different_world(demo_world_64: World) -> None:
    other = demo_world(seed=2, size=64)
    assert not np.array_equal(demo_world_64.labels, other.labels)
    assert not np.array_equal(demo_world_64.elevation, other.elevation)


def test_defaults_and_metadata(demo_world_64: World) -> None:
    w = demo_world_64
    assert w.shape == (64, 64)
    assert w.classes == DEFAULT_CLASSES
    # Every default group but the railway tracks, which a demo world has none of: a group
    # no cell has would be a feature no answer can teach.
    assert w.groups == {g: m for g, m in DEFAULT_GROUPS.items() if g != "rail"}
    assert "rail" not in w.group_names
    assert w.lethal == DEFAULT_LETHAL
    assert w.origin == (0.0, 0.0) and w.resolution == 1.0
    assert w.labels.dtype == np.uint8
    assert w.elevation.dtype == np.float32 and w.object_height.dtype == np.float32


def test_resolution_scales_the_map_not_the_layout(demo_world_64: World) -> None:
    half = demo_world(seed=1, size=64, resolution=0.5)
    assert half.resolution == 0.5
    assert half.grid.extent == (0.0, 32.0, 0.0, 32.0)
    assert np.array_equal(half.labels, demo_world_64.labels)


@pytest.mark.parametrize("size", [0, 63, 2049, -5])
def test_size_outside_64_to_2048_is_refused(size: int) -> None:
    with pytest.raises(ValueError, match="64..2048"):
        demo_world(seed=0, size=size)


@pytest.mark.parametrize("bad", [64.0, "64", True])
def test_size_must_be_an_integer(bad: object) -> None:
    with pytest.raises(ValueError, match="integer"):
        demo_world(seed=0, size=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("resolution", [0.0, -1.0, float("nan")])
def test_non_positive_resolution_is_refused(resolution: float) -> None:
    with pytest.raises(ValueError, match="resolution"):
        demo_world(seed=0, size=64, resolution=resolution)


@pytest.mark.parametrize(
    ("seed", "size"), [(0, 64), (4, 64), (7, 97), (1, 128), (2, 160), (3, 300), (5, 512)]
)
def test_all_25_thesis_classes_are_present(seed: int, size: int) -> None:
    w = demo_world(seed=seed, size=size)
    counts = np.bincount(w.labels.ravel(), minlength=len(w.classes))
    missing = [c for c in THESIS_CLASSES if counts[w.class_index(c)] == 0]
    assert missing == []


@pytest.mark.parametrize(("seed", "size"), [(0, 64), (1, 100), (2, 128), (3, 256), (6, 400)])
def test_every_corner_reaches_every_other_and_few_pockets_are_closed(seed: int, size: int) -> None:
    w = demo_world(seed=seed, size=size)
    passable = ~w.lethal_mask
    comp, _ = ndimage.label(passable, structure=np.ones((3, 3), bool))
    corners = {comp[0, 0], comp[0, -1], comp[-1, 0], comp[-1, -1]}
    assert len(corners) == 1 and 0 not in corners
    main = corners.pop()
    assert (comp == main).sum() >= 0.995 * passable.sum()


def test_landscape_is_mostly_open_with_water_forest_and_town(demo_world_256: World) -> None:
    share = demo_world_256.class_shares()
    assert 0.04 <= share["water"] <= 0.25
    assert 0.05 <= share["tree"] <= 0.35
    assert share["grass"] >= 0.3
    assert share["road"] + share["sidewalk"] + share["roundabout"] >= 0.03
    assert share["building"] > 0.001
    # Most of the map is drivable.
    assert demo_world_256.lethal_mask.mean() < 0.08


def test_water_is_flat_passable_and_bridges_stand_over_it(demo_world_256: World) -> None:
    w = demo_world_256
    water = w.labels == w.class_index("water")
    assert "water" not in w.lethal
    level = w.elevation[water]
    assert np.ptp(level) == 0.0
    bridge = w.labels == w.class_index("bridge")
    assert bridge.any()
    assert np.all(w.elevation[bridge] > level[0])
    # Every bridge cell is next to water or another bridge cell, never stranded inland.
    near_water = ndimage.binary_dilation(water, iterations=2)
    assert np.all(near_water[bridge] | ndimage.binary_erosion(bridge)[bridge] | bridge[bridge])


def test_relief_is_gentle(demo_world_256: World) -> None:
    z = demo_world_256.elevation
    assert 1.0 < float(np.ptp(z)) < 15.0
    dz_dr, dz_dc = np.gradient(z.astype(np.float64), demo_world_256.resolution)
    slope = np.hypot(dz_dr, dz_dc)
    # Bridge decks stand above the water: a step that is not the lie of the land.
    bridge = demo_world_256.labels == demo_world_256.class_index("bridge")
    ground = ~ndimage.binary_dilation(bridge, iterations=2)
    # Nowhere steeper than about 25 degrees; mostly nearly level.
    assert slope[ground].max() < 0.47
    assert np.median(slope) < 0.05


# (class, lowest, highest) object heights in metres, over every cell of the class.
PLAUSIBLE_HEIGHTS = [
    ("tree", 4.9, 10.0),
    ("bush", 0.6, 1.5),
    ("building", 6.0, 12.0),
    ("wall", 2.0, 3.0),
    ("fence", 1.0, 2.0),
    ("tower", 15.0, 20.0),
    ("factory", 9.0, 15.0),
    ("door", 2.0, 2.6),
    ("vehicle", 1.3, 2.1),
    ("boat", 1.0, 2.0),
    ("bench", 0.5, 1.0),
    ("flower box", 0.3, 0.8),
    ("pole", 4.0, 8.0),
    ("billboard", 4.0, 7.0),
    ("pipe", 0.5, 1.5),
    ("rock", 0.3, 2.5),
    ("stones", 0.1, 0.5),
]


@pytest.mark.parametrize(("cls", "lo", "hi"), PLAUSIBLE_HEIGHTS)
def test_object_heights_are_plausible_per_class(
    demo_world_256: World, cls: str, lo: float, hi: float
) -> None:
    w = demo_world_256
    h = w.object_height[w.labels == w.class_index(cls)]
    assert h.size > 0
    assert lo <= h.min() and h.max() <= hi


@pytest.mark.parametrize(
    "cls",
    [
        "grass",
        "water",
        "road",
        "sidewalk",
        "roundabout",
        "bridge",
        "gray sand",
        "yellow sand",
        "blue sand",
    ],
)
def test_ground_classes_have_no_height(demo_world_256: World, cls: str) -> None:
    w = demo_world_256
    assert np.all(w.object_height[w.labels == w.class_index(cls)] == 0.0)


def test_sand_lies_on_the_shore(demo_world_256: World) -> None:
    w = demo_world_256
    water = w.labels == w.class_index("water")
    dist = ndimage.distance_transform_edt(~water)
    for cls in ("gray sand", "yellow sand", "blue sand"):
        sand = w.labels == w.class_index(cls)
        assert sand.any()
        assert np.median(dist[sand]) <= 6.0


@pytest.mark.slow
def test_the_1280_world_has_all_classes() -> None:
    w = demo_world(seed=3, size=1280)
    counts = np.bincount(w.labels.ravel(), minlength=len(w.classes))
    assert all(counts[w.class_index(c)] > 0 for c in THESIS_CLASSES)
    assert w.shape == (1280, 1280)
