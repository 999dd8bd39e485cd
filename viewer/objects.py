"""Tall objects of a 3D scene: trees, buildings, walls, towers raised to their height.

Every cell with an ``object_height`` above zero stands up as a box. One box per
cell would be 10^5..10^6 boxes on a 1280 x 1280 world, so cells are gathered in
square blocks of ``step`` x ``step`` cells (at most ``max_side`` blocks a side)
and each block that holds tall cells becomes one box:

- its footprint is the block's area times the share of tall cells in it (a
  block half full of trees gets a box of half the block's area), centred on
  those cells;
- its height is the mean height of those cells, its colour the palette colour
  of the class that covers most of them.

On worlds up to ``max_side`` cells a side, ``step`` is 1 and the boxes are the
cells exactly. All boxes are one batched mesh (instances of a unit cube), so
the browser draws them in a single call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from backend.world import World
from viewer.terrain import SceneFrame

MAX_BLOCKS_SIDE = 200
"""Default largest number of object blocks along a side (at most 40 000 boxes)."""


@dataclass(frozen=True)
class ObjectBoxes:
    """Boxes standing on the ground, in scene coordinates."""

    centres: NDArray[np.float32]
    """(N, 3) float32 centre of each box's base (x, y, ground z)."""
    sizes: NDArray[np.float32]
    """(N, 3) float32 extent of each box along x, y (metres) and z (its height)."""
    colors: NDArray[np.uint8]
    """(N, 3) uint8 RGB colour of each box."""
    classes: NDArray[np.int64]
    """(N,) class index of the class covering most of each box's cells."""

    def __len__(self) -> int:
        return int(self.centres.shape[0])


def object_boxes(
    world: World,
    class_colors: NDArray[np.uint8],
    frame: SceneFrame,
    *,
    max_side: int = MAX_BLOCKS_SIDE,
) -> ObjectBoxes:
    """The tall objects of ``world`` as at most ``max_side``^2 boxes.

    Parameters
    ----------
    world : the terrain; cells with ``object_height > 0`` stand up.
    class_colors : (n_classes, 3) uint8 colour of each of ``world.classes``.
    frame : the scene frame of the terrain.
    max_side : at most this many blocks along each side of the map.

    Examples
    --------
    >>> import numpy as np
    >>> from backend.world import World
    >>> w = World(classes=("grass", "tree"), labels=np.array([[0, 1]], np.uint8),
    ...           object_height=np.array([[0.0, 4.0]], np.float32))
    >>> boxes = object_boxes(w, np.array([[0, 200, 0], [0, 90, 0]], np.uint8), SceneFrame.of(w))
    >>> boxes.centres.tolist(), boxes.sizes.tolist()
    ([[0.5, 0.0, 0.0]], [[1.0, 1.0, 4.0]])
    """
    class_colors = np.asarray(class_colors, dtype=np.uint8)
    if class_colors.shape != (len(world.classes), 3):
        raise ValueError(
            f"class_colors has shape {class_colors.shape}; it needs one RGB row per class "
            f"of the world ({len(world.classes)}, 3)."
        )
    if max_side < 1:
        raise ValueError(f"max_side must be at least 1; got {max_side}.")
    step = max(1, math.ceil(max(world.height, world.width) / max_side))
    rows, cols = np.nonzero(world.object_height > 0)
    if rows.size == 0:
        empty = np.zeros((0, 3), np.float32)
        return ObjectBoxes(empty, empty.copy(), np.zeros((0, 3), np.uint8), np.zeros(0, np.int64))

    n_block_cols = -(-world.width // step)
    keys = (rows // step) * n_block_cols + (cols // step)
    # Blocks that hold tall cells, numbered in key order (a bincount is cheaper than unique).
    per_block = np.bincount(keys, minlength=int(keys.max()) + 1)
    blocks = np.flatnonzero(per_block)
    number = np.zeros(per_block.size, np.int64)
    number[blocks] = np.arange(blocks.size)
    inverse = number[keys]
    n = blocks.size
    count = per_block[blocks].astype(np.float64)

    x, y = world.grid.cell_to_world(rows, cols)
    ground = world.elevation[rows, cols].astype(np.float64)
    height = world.object_height[rows, cols].astype(np.float64)

    def mean(values: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.bincount(inverse, weights=values, minlength=n) / count

    centres = frame.to_scene(np.column_stack([mean(x), mean(y)]), mean(ground))

    # A square of the tall cells' total area: a block's share of tall cells sets its footprint.
    side = world.resolution * np.sqrt(count)
    sizes = np.column_stack([side, side, mean(height)])

    n_classes = len(world.classes)
    per_class = np.bincount(
        inverse * n_classes + world.labels[rows, cols], minlength=n * n_classes
    ).reshape(n, n_classes)
    dominant = per_class.argmax(axis=1).astype(np.int64)
    return ObjectBoxes(
        centres=centres.astype(np.float32),
        sizes=sizes.astype(np.float32),
        colors=class_colors[dominant],
        classes=dominant,
    )
