"""The terrain picture: every class in its colour, shaded by the relief (``map.png``).

Colours are chosen to read like a map (water blue, grass green, trees dark
green, sand tones, buildings grey and brown); the relief is a hillshade of the
elevation (light from the north-west, vertically exaggerated because the
ground is nearly flat) and tall objects are slightly darker, so that trees and
buildings stand out from the ground they stand on.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from backend.world.model import World

PALETTE: dict[str, tuple[int, int, int]] = {
    "tree": (38, 92, 46),
    "bush": (96, 142, 62),
    "building": (150, 110, 92),
    "wall": (92, 88, 96),
    "fence": (176, 140, 96),
    "sidewalk": (196, 192, 182),
    "pipe": (214, 110, 40),
    "pole": (40, 40, 48),
    "boat": (232, 232, 240),
    "bench": (150, 90, 44),
    "grass": (138, 178, 92),
    "flower box": (222, 92, 150),
    "factory": (124, 108, 132),
    "roundabout": (112, 112, 118),
    "rock": (126, 122, 116),
    "gray sand": (184, 180, 166),
    "blue sand": (150, 176, 190),
    "yellow sand": (226, 206, 146),
    "water": (70, 130, 190),
    "bridge": (160, 128, 96),
    "tower": (196, 60, 52),
    "billboard": (240, 196, 40),
    "door": (94, 56, 30),
    "vehicle": (40, 90, 200),
    "stones": (160, 156, 146),
    "road": (90, 90, 96),
    "paved": (164, 164, 170),
    "gravel": (196, 172, 128),
    "rail": (96, 44, 88),
}
"""Class name -> RGB colour of every class of ``DEFAULT_CLASSES``."""

_LIGHT_AZIMUTH = np.deg2rad(315.0)
_LIGHT_ALTITUDE = np.deg2rad(45.0)


def class_colours(classes: tuple[str, ...]) -> NDArray[np.uint8]:
    """(n_classes, 3) uint8 RGB per class; classes outside :data:`PALETTE` get a stable colour.

    A class unknown to the palette (from an uploaded map) takes a colour hashed
    from its name, so that the same name always looks the same.
    """
    out = np.zeros((len(classes), 3), np.uint8)
    for i, name in enumerate(classes):
        if name in PALETTE:
            out[i] = PALETTE[name]
        else:
            h = sum((k + 1) * ord(ch) for k, ch in enumerate(name))
            out[i] = (60 + (h * 67) % 170, 60 + (h * 131) % 170, 60 + (h * 197) % 170)
    return out


def hillshade(
    elevation: NDArray[np.floating], resolution: float = 1.0, exaggeration: float = 2.5
) -> NDArray[np.float32]:
    """(H, W) float32 in [0, 1]: Lambertian shading of the surface lit from the north-west.

    Row 0 is north (the top of the map), so the y gradient is taken against the row order.
    """
    z = np.asarray(elevation, np.float32) * np.float32(exaggeration)
    # A map one cell thick has no slope across it (np.gradient needs two samples an axis).
    dz_drow = np.gradient(z, resolution, axis=0) if z.shape[0] > 1 else np.zeros_like(z)
    dz_dcol = np.gradient(z, resolution, axis=1) if z.shape[1] > 1 else np.zeros_like(z)
    # x grows with the column, y grows upwards (against the row).
    dzdx, dzdy = dz_dcol, -dz_drow
    slope = np.arctan(np.hypot(dzdx, dzdy))
    aspect = np.arctan2(-dzdx, dzdy)
    shade = np.sin(_LIGHT_ALTITUDE) * np.cos(slope) + np.cos(_LIGHT_ALTITUDE) * np.sin(
        slope
    ) * np.cos(_LIGHT_AZIMUTH - aspect)
    return np.clip(shade, 0.0, 1.0).astype(np.float32)


def render_map(world: World) -> NDArray[np.uint8]:
    """(H, W, 3) uint8: the world's classes in their colours, shaded by relief and height.

    Examples
    --------
    >>> import numpy as np
    >>> w = World(classes=("grass", "water"), labels=np.array([[0, 1]], np.uint8))
    >>> render_map(w).shape
    (1, 2, 3)
    """
    colours = class_colours(world.classes)[world.labels].astype(np.float32)
    flat = float(np.sin(_LIGHT_ALTITUDE))
    # Shade relative to flat ground so that level terrain keeps its true colour.
    relief = hillshade(world.elevation, world.resolution) / np.float32(flat)
    # Objects: a light touch of their own relief (crown and roof edges) and darker when taller.
    objects = hillshade(world.surface, world.resolution, exaggeration=0.6) / np.float32(flat)
    tall = np.clip(world.object_height / np.float32(20.0), 0.0, 1.0)
    factor = np.where(world.object_height > 0, 0.55 * relief + 0.45 * objects, relief)
    factor = factor * (1.0 - 0.22 * tall)
    rgb = colours * np.clip(factor, 0.55, 1.3)[..., None]
    return np.clip(rgb, 0, 255).astype(np.uint8)


def png_bytes(rgb: NDArray[np.uint8]) -> bytes:
    """PNG file bytes of an (H, W, 3) uint8 image."""
    arr = np.asarray(rgb)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise ValueError(
            f"An RGB image must be an (H, W, 3) uint8 array; got {arr.shape} {arr.dtype}."
        )
    buf = io.BytesIO()
    # Level 3 is as small as 6 for these maps, in half the time.
    Image.fromarray(arr, "RGB").save(buf, format="PNG", compress_level=3)
    return buf.getvalue()


def save_map_png(world: World, path: str | Path, max_side: int | None = None) -> Path:
    """Write :func:`render_map` of ``world`` to ``path`` as PNG; optionally downscaled to ``max_side`` px."""
    rgb = render_map(world)
    path = Path(path)
    if max_side is not None and max(rgb.shape[:2]) > max_side:
        scale = max_side / max(rgb.shape[:2])
        size = (max(1, round(rgb.shape[1] * scale)), max(1, round(rgb.shape[0] * scale)))
        img = Image.fromarray(rgb, "RGB").resize(size, Image.Resampling.LANCZOS)
        img.save(path, format="PNG", optimize=True)
    else:
        path.write_bytes(png_bytes(rgb))
    return path
