"""The terrain world (``World``), its grid convention, formats and the built-in demo."""

from backend.world.classes import DEFAULT_CLASSES, DEFAULT_GROUPS, DEFAULT_LETHAL, THESIS_CLASSES
from backend.world.demo import demo_world
from backend.world.formats import (
    WorldFormatError,
    load_npz,
    load_ros_bundle,
    load_semantic_image,
    load_world,
    save_npz,
    save_ros_bundle,
    save_semantic_image,
)
from backend.world.grid import Grid
from backend.world.model import World
from backend.world.render import PALETTE, png_bytes, render_map, save_map_png

__all__ = [
    "DEFAULT_CLASSES",
    "DEFAULT_GROUPS",
    "DEFAULT_LETHAL",
    "PALETTE",
    "THESIS_CLASSES",
    "Grid",
    "World",
    "WorldFormatError",
    "demo_world",
    "load_npz",
    "load_ros_bundle",
    "load_semantic_image",
    "load_world",
    "png_bytes",
    "render_map",
    "save_map_png",
    "save_npz",
    "save_ros_bundle",
    "save_semantic_image",
]
