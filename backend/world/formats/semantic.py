"""The semantic colour image world format: a PNG of one exact colour per class, and its legend.

The legend is a JSON object ``{"#rrggbb": "class"}``: the form in which the
thesis got its ground-truth map from a segmentation camera. Heights, groups,
resolution and origin are not part of the image; they are given when loading.
"""

from __future__ import annotations

import io
import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from backend.world.classes import DEFAULT_GROUPS, DEFAULT_LETHAL, present_groups
from backend.world.formats.common import (
    MAX_CLASSES,
    Source,
    WorldFormatError,
    build_world,
    check_side,
    describe,
    read_source,
    stem,
)
from backend.world.model import World
from backend.world.render import class_colours, png_bytes


def _hex(rgb: NDArray[np.uint8] | tuple[int, int, int]) -> str:
    r, g, b = (int(v) for v in rgb)
    return f"#{r:02x}{g:02x}{b:02x}"


def semantic_colours(classes: tuple[str, ...]) -> NDArray[np.uint8]:
    """(n_classes, 3) uint8 distinct colours: the map palette, nudged where two would coincide."""
    colours = class_colours(classes).copy()
    seen: set[tuple[int, int, int]] = set()
    for i in range(len(classes)):
        c = tuple(int(v) for v in colours[i])
        step = 0
        while c in seen:
            step += 1
            c = ((c[0] + 7 * step) % 256, (c[1] + 13 * step) % 256, (c[2] + 29 * step) % 256)
        seen.add(c)  # type: ignore[arg-type]
        colours[i] = c
    return colours


def save_semantic_image(
    world: World, png_path: str | os.PathLike[str], legend_path: str | os.PathLike[str]
) -> tuple[Path, Path]:
    """Write the labels as a colour PNG (one exact colour per class) and its legend JSON.

    The legend maps ``"#rrggbb"`` to the class name, in class order. Heights,
    groups, resolution and origin are not part of this format.
    """
    colours = semantic_colours(world.classes)
    png_path, legend_path = Path(png_path), Path(legend_path)
    png_path.write_bytes(png_bytes(colours[world.labels]))
    legend = {_hex(colours[i]): cls for i, cls in enumerate(world.classes)}
    legend_path.write_text(json.dumps(legend, indent=2) + "\n", encoding="utf-8")
    return png_path, legend_path


def _parse_legend(legend: Source | Mapping[str, str]) -> dict[int, str]:
    """Legend -> {0xRRGGBB: class}, checked."""
    if isinstance(legend, Mapping):
        raw: Any = dict(legend)
        where = "The legend"
    else:
        data, fname = read_source(legend, "legend JSON")
        where = describe("The legend", fname)
        try:
            raw = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise WorldFormatError(f"{where} is not valid JSON ({exc}).") from None
    if not isinstance(raw, Mapping) or not raw:
        raise WorldFormatError(f'{where} must be a JSON object {{"#rrggbb": "class name", ...}}.')
    out: dict[int, str] = {}
    names: set[str] = set()
    for key, cls in raw.items():
        m = re.fullmatch(r"#?([0-9a-fA-F]{6})", str(key).strip())
        if m is None or not isinstance(cls, str) or not cls:
            raise WorldFormatError(
                f'{where} has the entry {key!r}: {cls!r}; entries must be "#rrggbb": "class name".'
            )
        code = int(m.group(1), 16)
        if code in out:
            raise WorldFormatError(f"{where} lists the colour #{m.group(1).lower()} twice.")
        if cls in names:
            raise WorldFormatError(
                f"{where} gives class '{cls}' two colours; one colour per class."
            )
        out[code] = cls
        names.add(cls)
    if len(out) > MAX_CLASSES:
        raise WorldFormatError(f"{where} has {len(out)} classes; at most {MAX_CLASSES}.")
    return out


def load_semantic_image(
    png: Source,
    legend: Source | Mapping[str, str],
    *,
    resolution: float = 1.0,
    origin: tuple[float, float] = (0.0, 0.0),
    groups: Mapping[str, tuple[str, ...] | list[str]] | None = None,
    lethal: tuple[str, ...] | list[str] | None = None,
    elevation: NDArray[np.floating[Any]] | None = None,
    object_height: NDArray[np.floating[Any]] | None = None,
    tolerance: int = 0,
    name: str | None = None,
) -> World:
    """Read a semantic colour image and its legend into a world.

    Parameters
    ----------
    png, legend
        Paths or bytes; the legend may also be a ``{"#rrggbb": "class"}`` dict.
        Classes take the legend's order.
    groups, lethal
        Default: the default groups and lethal classes, restricted to the
        legend's classes; a group no cell of the image has is dropped (it
        would be a feature nothing teaches).
    tolerance
        Largest per-channel difference at which a pixel colour is snapped to
        the nearest legend colour (0 = exact colours only, as a segmentation
        camera writes them; more for images that were resampled or compressed).

    Raises
    ------
    WorldFormatError
        An unreadable or oversized image, a bad legend, or a pixel colour the
        legend does not have (naming the colour and a cell).
    """
    table = _parse_legend(legend)
    classes = tuple(table.values())
    data, fname = read_source(png, "semantic colour image")
    where = describe("The semantic image", fname)
    try:
        img = Image.open(io.BytesIO(data))
        check_side((img.size[1], img.size[0]), where)
        img.load()
        rgb = np.asarray(img.convert("RGB"), dtype=np.uint8)
    except WorldFormatError:
        raise
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as exc:
        raise WorldFormatError(f"{where} is not a readable image ({exc}).") from None
    codes = (rgb[..., 0].astype(np.int32) << 16) | (rgb[..., 1].astype(np.int32) << 8) | rgb[..., 2]
    uniq, inverse = np.unique(codes.ravel(), return_inverse=True)
    legend_codes: NDArray[np.int64] = np.array(list(table), np.int64)
    to_class = np.full(uniq.size, -1, np.int64)
    order = np.argsort(legend_codes)
    sorted_codes = legend_codes[order]
    pos: NDArray[np.intp] = np.asarray(np.searchsorted(sorted_codes, uniq))
    pos = np.clip(pos, 0, legend_codes.size - 1)
    hit = sorted_codes[pos] == uniq
    to_class[hit] = order[pos[hit]]
    if tolerance > 0 and not hit.all():
        miss = np.flatnonzero(~hit)
        if miss.size > 65536:
            raise WorldFormatError(
                f"{where} has {miss.size} colours not in the legend; is it a semantic image?"
            )
        lc = np.stack([(legend_codes >> s) & 255 for s in (16, 8, 0)], axis=1)
        uc = np.stack([(uniq[miss] >> s) & 255 for s in (16, 8, 0)], axis=1)
        dist = np.abs(uc[:, None, :] - lc[None, :, :]).max(axis=2)
        best = dist.argmin(axis=1)
        ok = dist[np.arange(miss.size), best] <= tolerance
        to_class[miss[ok]] = best[ok]
    if (to_class < 0).any():
        bad = int(np.flatnonzero(to_class < 0)[0])
        cell = np.argwhere(codes == uniq[bad])[0]
        n_bad = int(np.isin(inverse, np.flatnonzero(to_class < 0)).sum())
        raise WorldFormatError(
            f"{where} has the colour #{int(uniq[bad]):06x} at cell (row {cell[0]}, col {cell[1]}), "
            f"which the legend does not list ({n_bad} such cell(s) in all); add it to the legend"
            + (" or raise the tolerance." if tolerance == 0 else ".")
        )
    labels = to_class[inverse].reshape(codes.shape).astype(np.uint8)
    known = set(classes)
    if groups is None:
        groups = present_groups(
            {g: tuple(m for m in members if m in known) for g, members in DEFAULT_GROUPS.items()},
            classes,
            labels,
        )
    if lethal is None:
        lethal = tuple(c for c in DEFAULT_LETHAL if c in known)
    return build_world(
        where,
        classes=classes,
        labels=labels,
        elevation=elevation,
        object_height=object_height,
        groups={k: tuple(v) for k, v in groups.items()},
        lethal=tuple(lethal),
        resolution=resolution,
        origin=origin,
        name=name if name is not None else stem(png),
    )
