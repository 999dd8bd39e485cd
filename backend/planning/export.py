"""Costmaps out: ROS OccupancyGrid values, map_server YAML + PGM, NPY and a PNG preview.

* :func:`to_occupancy_grid` — Nav2's own translation of costs to
  ``nav_msgs/OccupancyGrid`` data (``Costmap2DPublisher``): 0 -> 0, 1..252 ->
  1..98 linearly, 253 (inscribed) -> 99, 254 (lethal) -> 100, 255 -> -1.
* :func:`save_map_server` — a map_server map (ROS 1 ``map_server`` and ROS 2
  ``nav2_map_server``): a YAML file and a binary 8-bit PGM whose row 0 is the
  top of the map, with ``origin`` the world's lower-left corner and
  ``negate: 0``. map_server reads a pixel ``p`` as occupancy
  ``occ = (255 - p) / 255``; ``occ > occupied_thresh`` is occupied (100),
  ``occ < free_thresh`` free (0), and in between unknown (``trinary``) or
  ``rint((occ - free) / (occupied - free) * 100)`` (``scale``).

  ``scale`` mode (the default) keeps the graded costs: thresholds 0 and 1 and
  pixel ``255 - round(2.55 * o)`` give back exactly the occupancy ``o`` of
  :func:`to_occupancy_grid`. A PGM has no alpha channel, so unknown cells
  cannot be told apart in scale mode; they are written as occupied (the robot
  avoids them either way). ``trinary`` mode writes inscribed and lethal cells
  as occupied (0), graded cells as free (254) and unknown cells as 205, with
  ROS's usual thresholds 0.65 / 0.196.
* :func:`npy_bytes` / :func:`save_npy` — the Nav2 uint8 values as ``.npy``.
* :func:`render_costmap` — an RGB preview: graded costs on the perceptual
  *viridis* ramp (dark = cheap, yellow = dear), inscribed cells pink, lethal
  cells black, unknown cells grey.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from numpy.typing import NDArray

from backend.planning.costmap import Costmap
from backend.planning.costs import INSCRIBED, LETHAL, MAX_NON_OBSTACLE, NO_INFORMATION

MapMode = Literal["scale", "trinary"]

INSCRIBED_RGB = (236, 72, 153)
"""Preview colour of inscribed cells (pink: not on the viridis ramp)."""
LETHAL_RGB = (0, 0, 0)
"""Preview colour of lethal cells."""
UNKNOWN_RGB = (150, 150, 150)
"""Preview colour of unknown cells."""


def _occupancy_table() -> NDArray[np.int8]:
    table = np.empty(256, np.int16)
    table[0] = 0
    i = np.arange(1, MAX_NON_OBSTACLE + 1)
    table[1 : MAX_NON_OBSTACLE + 1] = 1 + (97 * (i - 1)) // 251
    table[INSCRIBED] = 99
    table[LETHAL] = 100
    table[NO_INFORMATION] = -1
    return table.astype(np.int8)


OCCUPANCY_TABLE: NDArray[np.int8] = _occupancy_table()
"""(256,) int8: Nav2 value -> OccupancyGrid value."""


def to_occupancy_grid(costmap: Costmap) -> NDArray[np.int8]:
    """OccupancyGrid values of a costmap.

    Returns
    -------
    (H, W) int8 in 0..100 or -1, row 0 = top of the map (flip the rows for a
    ``nav_msgs/OccupancyGrid``, whose data starts at the bottom row).
    """
    return OCCUPANCY_TABLE[costmap.values]


def pgm_bytes(image: NDArray[np.uint8]) -> bytes:
    """A binary (P5) 8-bit PGM of an (H, W) uint8 image, row 0 first."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    h, w = img.shape
    return f"P5\n{w} {h}\n255\n".encode("ascii") + img.tobytes()


def map_server_image(costmap: Costmap, mode: MapMode = "scale") -> NDArray[np.uint8]:
    """(H, W) uint8 PGM pixels that map_server reads back as the costmap (see the module)."""
    v = costmap.values
    if mode == "scale":
        occ = to_occupancy_grid(costmap).astype(np.int16)
        occ[occ < 0] = 100
        return (255 - np.rint(2.55 * occ)).astype(np.uint8)
    if mode == "trinary":
        out = np.full(v.shape, 254, np.uint8)
        out[(v == INSCRIBED) | (v == LETHAL)] = 0
        out[v == NO_INFORMATION] = 205
        return out
    raise ValueError(f"Unknown map_server mode '{mode}'; use 'scale' or 'trinary'.")


def map_server_yaml(costmap: Costmap, image_name: str, mode: MapMode = "scale") -> str:
    """The map_server YAML text for ``image_name`` (origin, resolution, thresholds)."""
    ox, oy = costmap.grid.origin
    occupied, free = (1.0, 0.0) if mode == "scale" else (0.65, 0.196)
    doc = {
        "image": image_name,
        "mode": mode,
        "resolution": float(costmap.grid.resolution),
        "origin": [float(ox), float(oy), 0.0],
        "negate": 0,
        "occupied_thresh": occupied,
        "free_thresh": free,
    }
    header = (
        "# Stealthnav costmap (Nav2 values 0..252 graded, 253 inscribed, 254 lethal).\n"
        "# Load with ROS map_server / nav2_map_server.\n"
    )
    return header + yaml.safe_dump(doc, sort_keys=False)


def save_map_server(
    costmap: Costmap, path: str | Path, *, name: str = "costmap", mode: MapMode = "scale"
) -> Path:
    """Write ``<name>.yaml`` and ``<name>.pgm`` into a directory, or into a ``.zip``.

    Parameters
    ----------
    path
        A directory (created if missing) or a file name ending in ``.zip``.

    Returns
    -------
    The YAML path, or the zip path.
    """
    image = pgm_bytes(map_server_image(costmap, mode))
    text = map_server_yaml(costmap, f"{name}.pgm", mode)
    p = Path(path)
    if p.suffix.lower() == ".zip":
        p.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr(f"{name}.yaml", text)
            zf.writestr(f"{name}.pgm", image)
        return p
    p.mkdir(parents=True, exist_ok=True)
    (p / f"{name}.pgm").write_bytes(image)
    (p / f"{name}.yaml").write_text(text)
    return p / f"{name}.yaml"


def map_server_zip_bytes(
    costmap: Costmap, *, name: str = "costmap", mode: MapMode = "scale"
) -> bytes:
    """The map_server YAML + PGM as the bytes of a zip file (for downloads)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(f"{name}.yaml", map_server_yaml(costmap, f"{name}.pgm", mode))
        zf.writestr(f"{name}.pgm", pgm_bytes(map_server_image(costmap, mode)))
    return buf.getvalue()


def npy_bytes(costmap: Costmap) -> bytes:
    """The (H, W) uint8 Nav2 values as ``.npy`` file bytes."""
    buf = io.BytesIO()
    np.save(buf, np.asarray(costmap.values), allow_pickle=False)
    return buf.getvalue()


def save_npy(costmap: Costmap, path: str | Path) -> Path:
    """Write the Nav2 values to a ``.npy`` file."""
    p = Path(path)
    p.write_bytes(npy_bytes(costmap))
    return p


def _viridis_lut() -> NDArray[np.uint8]:
    from matplotlib import colormaps

    ramp = colormaps["viridis"](np.linspace(0.0, 1.0, MAX_NON_OBSTACLE + 1))[:, :3]
    lut = np.empty((256, 3), np.uint8)
    lut[: MAX_NON_OBSTACLE + 1] = np.rint(ramp * 255).astype(np.uint8)
    lut[INSCRIBED] = INSCRIBED_RGB
    lut[LETHAL] = LETHAL_RGB
    lut[NO_INFORMATION] = UNKNOWN_RGB
    return lut


_LUT: NDArray[np.uint8] | None = None


def render_costmap(costmap: Costmap) -> NDArray[np.uint8]:
    """An (H, W, 3) uint8 RGB preview of the costmap (see the module docstring)."""
    global _LUT
    if _LUT is None:
        _LUT = _viridis_lut()
    return _LUT[costmap.values]


def save_costmap_png(costmap: Costmap, path: str | Path) -> Path:
    """Write :func:`render_costmap` to ``path`` as PNG."""
    from backend.world.render import png_bytes

    p = Path(path)
    p.write_bytes(png_bytes(render_costmap(costmap)))
    return p
