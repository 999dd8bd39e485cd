"""The terrain classes of the thesis's Flooded Grounds world, their default groups and colours.

The 25 classes are the thesis's ground-truth segmentation classes (section 4.2);
the first five groups are the ones it learned. ``road`` is ours: real maps
(OpenStreetMap) have roads, and the demo world has a few.
"""

from __future__ import annotations

THESIS_CLASSES: tuple[str, ...] = (
    "tree", "bush", "building", "wall", "fence", "sidewalk", "pipe", "pole", "boat",
    "bench", "grass", "flower box", "factory", "roundabout", "rock", "gray sand",
    "blue sand", "yellow sand", "water", "bridge", "tower", "billboard", "door",
    "vehicle", "stones",
)  # fmt: skip

DEFAULT_CLASSES: tuple[str, ...] = (*THESIS_CLASSES, "road")

# The thesis's five learned groups, then two of ours: open grass and paved ground.
DEFAULT_GROUPS: dict[str, tuple[str, ...]] = {
    "tree_bush": ("tree", "bush"),
    "building_sidewalk_wall_fence": ("building", "sidewalk", "wall", "fence"),
    "water": ("water",),
    "sand": ("gray sand", "yellow sand", "blue sand"),
    "rock": ("rock", "stones"),
    "grass": ("grass", "flower box"),
    "road": ("road", "roundabout", "bridge"),
}

DEFAULT_LETHAL: tuple[str, ...] = (
    "building", "wall", "fence", "factory", "tower", "pipe", "pole", "boat",
    "billboard", "vehicle", "door", "bench",
)  # fmt: skip
