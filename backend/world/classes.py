"""The terrain classes of the thesis's Flooded Grounds world, their default groups and colours.

The 25 classes are the thesis's ground-truth segmentation classes (section 4.2);
the first five groups are the ones it learned. The classes after them are ours,
for real maps (OpenStreetMap): ``road``; ``paved`` ground that is no street
(plazas, courtyards, commercial and residential land); ``gravel`` (bare or
loose ground: industrial land, building sites, railway land); ``rail`` (the
tracks of railways and trams). New classes are only ever appended, so that
the index of every class already stored in a world never changes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

THESIS_CLASSES: tuple[str, ...] = (
    "tree", "bush", "building", "wall", "fence", "sidewalk", "pipe", "pole", "boat",
    "bench", "grass", "flower box", "factory", "roundabout", "rock", "gray sand",
    "blue sand", "yellow sand", "water", "bridge", "tower", "billboard", "door",
    "vehicle", "stones",
)  # fmt: skip

DEFAULT_CLASSES: tuple[str, ...] = (*THESIS_CLASSES, "road", "paved", "gravel", "rail")

# The thesis's five learned groups, then three of ours: open grass, paved ground
# (streets, plazas, courtyards) and railway tracks. Gravel is loose ground like sand.
DEFAULT_GROUPS: dict[str, tuple[str, ...]] = {
    "tree_bush": ("tree", "bush"),
    "building_sidewalk_wall_fence": ("building", "sidewalk", "wall", "fence"),
    "water": ("water",),
    "sand": ("gray sand", "yellow sand", "blue sand", "gravel"),
    "rock": ("rock", "stones"),
    "grass": ("grass", "flower box"),
    "road": ("road", "roundabout", "bridge", "paved"),
    "rail": ("rail",),
}

DEFAULT_LETHAL: tuple[str, ...] = (
    "building", "wall", "fence", "factory", "tower", "pipe", "pole", "boat",
    "billboard", "vehicle", "door", "bench",
)  # fmt: skip


def present_groups(
    groups: Mapping[str, Sequence[str]], classes: Sequence[str], labels: NDArray[np.integer]
) -> dict[str, tuple[str, ...]]:
    """The groups of which at least one cell of ``labels`` has a class, in their order.

    A group no cell has is no learning feature (nothing any path crosses tells
    its weight) and no costmap layer, so a world built with default groups
    keeps only these: the demo world has no rails, so no ``rail`` feature.
    """
    counts = np.bincount(np.asarray(labels).ravel(), minlength=len(classes))
    present = {c for c, n in zip(classes, counts, strict=False) if n > 0}
    return {g: tuple(m) for g, m in groups.items() if present.intersection(m)}
