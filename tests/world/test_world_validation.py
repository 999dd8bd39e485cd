"""World construction refuses inconsistent data with a sentence saying what and where."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from backend.world import World

CLASSES = ("grass", "tree", "water")


def world(**changes: object) -> World:
    fields: dict[str, object] = {
        "classes": CLASSES,
        "labels": np.array([[0, 1, 2], [0, 0, 1]], np.uint8),
        "groups": {"tree": ("tree",), "water": ("water",)},
        "lethal": ("tree",),
    }
    fields.update(changes)
    return World(**fields)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"elevation": np.zeros((2, 2), np.float32)},
            r"elevation has shape \(2, 2\) but labels have shape \(2, 3\)",
        ),
        ({"object_height": np.zeros((3, 2))}, "object_height has shape"),
        ({"labels": np.array([[0, 3, 0]], np.uint8)}, r"class index 3 at cell \(row 0, col 1\)"),
        ({"labels": np.array([[0, -1]], np.int64)}, r"class index -1 at cell \(row 0, col 1\)"),
        ({"labels": np.zeros((2, 2), np.float32)}, "integer class indices"),
        ({"labels": np.zeros((4,), np.uint8)}, "2-D"),
        (
            {"elevation": np.array([[0, 0, np.nan], [0, 0, 0]])},
            r"elevation is not finite .* \(row 0, col 2\)",
        ),
        (
            {"elevation": np.array([[0, 0, 0], [0, np.inf, 0]])},
            r"elevation is not finite .* \(row 1, col 1\)",
        ),
        (
            {"object_height": np.array([[0, 0, 0], [0, 0, -2.0]])},
            r"object_height is negative \(-2 m\) at cell \(row 1, col 2\)",
        ),
        ({"groups": {"forest": ("tree", "oak")}}, "Group 'forest' names class 'oak'"),
        ({"groups": {"forest": ()}}, "Group 'forest' is empty"),
        (
            {"groups": {"a": ("tree",), "b": ("tree",)}},
            "Class 'tree' is in both group 'a' and group 'b'",
        ),
        ({"lethal": ("lava",)}, "Lethal class 'lava'"),
        ({"resolution": 0.0}, "resolution must be a positive"),
        ({"resolution": -0.5}, "resolution must be a positive"),
        ({"classes": ("grass", "grass", "water")}, "repeated: grass"),
        ({"classes": ()}, "at least one terrain class"),
    ],
)
def test_invalid_worlds_are_refused(changes: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        world(**changes)


def test_a_valid_world_is_read_only_and_typed() -> None:
    w = world(elevation=np.ones((2, 3)), object_height=np.full((2, 3), 2, np.int64))
    assert w.labels.dtype == np.uint8
    assert w.elevation.dtype == np.float32 and w.object_height.dtype == np.float32
    with pytest.raises(ValueError):
        w.labels[0, 0] = 1
    assert np.array_equal(w.surface, np.full((2, 3), 3.0, np.float32))


def test_derived_group_and_lethal_layers() -> None:
    w = world()
    assert w.group_names == ("tree", "water")
    assert np.array_equal(w.group_map, [[-1, 0, 1], [-1, -1, 0]])
    onehot = w.group_onehot
    assert onehot.shape == (2, 3, 2)
    assert np.array_equal(onehot[0, 1], [1, 0]) and np.array_equal(onehot[0, 0], [0, 0])
    assert np.array_equal(w.lethal_mask, [[False, True, False], [False, False, True]])
    assert w.class_shares() == {"grass": 0.5, "tree": 2 / 6, "water": 1 / 6}


def test_crop_moves_the_origin_so_points_stay_put(make_flat_world: Callable[..., World]) -> None:
    w = make_flat_world(8, 8, cells={"tree": [(2, 3)]}, resolution=0.5, origin=(10.0, 20.0))
    sub = w.crop(1, 5, 2, 6)
    assert sub.shape == (4, 4)
    point = w.grid.cell_to_world(2, 3)
    r, c = sub.grid.world_to_cell(*point)
    assert sub.classes[sub.labels[r, c]] == "tree"


def test_fingerprint_follows_content() -> None:
    a, b = world(), world()
    assert a.fingerprint == b.fingerprint
    assert a.fingerprint != world(resolution=2.0).fingerprint
    assert a.fingerprint != a.replace(elevation=np.full((2, 3), 0.5)).fingerprint
