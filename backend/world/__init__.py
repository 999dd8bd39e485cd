"""The terrain world (``World``), its grid convention, formats and the built-in demo."""

from backend.world.classes import DEFAULT_CLASSES, DEFAULT_GROUPS, DEFAULT_LETHAL, THESIS_CLASSES
from backend.world.grid import Grid
from backend.world.model import World

__all__ = [
    "DEFAULT_CLASSES",
    "DEFAULT_GROUPS",
    "DEFAULT_LETHAL",
    "THESIS_CLASSES",
    "Grid",
    "World",
]
