"""The visibility picture: what the adversary sees, tinted over the terrain map.

Visible cells are blended with a warm orange (at ``alpha``; for an expected
visibility, at ``alpha`` times the probability of being seen) over
:func:`backend.world.render.render_map`; every adversary position is marked by
a ringed disc (black ring, yellow disc, black centre) that reads on any terrain.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from backend.sight.model import Visibility
from backend.world import World
from backend.world.render import png_bytes, render_map

VISIBLE_TINT: tuple[int, int, int] = (255, 96, 16)
"""RGB blended over the cells the adversary sees."""
_RING = np.array([0, 0, 0], np.float32)
_DISC = np.array([255, 230, 40], np.float32)


def render_visibility(
    world: World,
    vis: Visibility,
    *,
    alpha: float = 0.45,
    tint: tuple[int, int, int] = VISIBLE_TINT,
) -> NDArray[np.uint8]:
    """(H, W, 3) uint8: the terrain with the visible cells tinted and the adversary marked.

    Parameters
    ----------
    world : World
        The world ``vis`` was computed on.
    vis : Visibility
        One adversary's (bool) or an expected (float) visibility.
    alpha : float
        Opacity of the tint on a surely visible cell, in [0, 1].
    tint : (r, g, b)

    Examples
    --------
    >>> import numpy as np
    >>> from backend.world import World
    >>> from backend.sight import visibility
    >>> w = World(classes=("grass",), labels=np.zeros((32, 32), np.uint8))
    >>> render_visibility(w, visibility(w, [16.0, 16.0], cache=None)).shape
    (32, 32, 3)
    """
    if vis.shape != world.shape:
        raise ValueError(
            f"The visibility is {vis.shape[0]} x {vis.shape[1]} cells but the world is "
            f"{world.height} x {world.width}; render it on the world it was computed on."
        )
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1]; got {alpha!r}.")
    rgb = render_map(world).astype(np.float32)
    a = (alpha * np.asarray(vis.visible, np.float32))[..., None]
    rgb = rgb * (1.0 - a) + np.asarray(tint, np.float32) * a

    # Markers: about 1/60 of the map's side, at least a few pixels; smaller for lighter weights.
    base = max(2.5, min(world.shape) / 60.0)
    heaviest = max(vis.weights)
    rows = np.arange(world.height, dtype=np.float32)[:, None] + 0.5
    cols = np.arange(world.width, dtype=np.float32)[None, :] + 0.5
    for (x, y), weight in zip(vis.adversaries, vis.weights, strict=True):
        u, v = world.grid.world_to_pixel(x, y)
        radius = max(1.5, base * float(np.sqrt(weight / heaviest)))
        d = np.hypot(cols - u, rows - v)
        rgb[d <= radius + 1.5] = _RING
        rgb[d <= radius] = _DISC
        rgb[d <= max(0.75, radius / 3.0)] = _RING
    return np.clip(rgb + 0.5, 0, 255).astype(np.uint8)


def visibility_png(
    world: World,
    vis: Visibility,
    *,
    alpha: float = 0.45,
    tint: tuple[int, int, int] = VISIBLE_TINT,
) -> bytes:
    """PNG bytes of :func:`render_visibility` (for an API response)."""
    return png_bytes(render_visibility(world, vis, alpha=alpha, tint=tint))


def save_visibility_png(world: World, vis: Visibility, path: str | Path) -> Path:
    """Write :func:`render_visibility` to ``path`` as PNG."""
    path = Path(path)
    path.write_bytes(visibility_png(world, vis))
    return path
