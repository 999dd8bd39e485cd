"""A small Nav2-like layer contract: each layer writes its costs into a master grid.

As in Nav2's ``costmap_2d`` (Lu, Hershberger & Smart, "Layered costmaps for
context-sensitive navigation", IROS 2014), a costmap is a stack of layers
applied in order; each layer holds Nav2 values for every cell and a named rule
saying how it merges into the master grid:

``overwrite``
    the layer's value replaces the master's;
``maximum``
    the larger of the two is kept;
``add``
    graded values (0..252) add up, capped at 252; an obstacle value (253, 254)
    on either side is kept, so adding never lowers an obstacle.

In every rule a layer cell holding ``NO_INFORMATION`` (255) has no opinion and
leaves the master cell as it is; a master cell still ``NO_INFORMATION`` takes
the layer's value whatever the rule.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from backend.planning.costs import MAX_NON_OBSTACLE, NO_INFORMATION

CombineRule = Literal["overwrite", "maximum", "add"]
COMBINE_RULES: tuple[str, ...] = get_args(CombineRule)


@dataclass(frozen=True, eq=False)
class Layer:
    """One costmap layer: Nav2 values and how they merge into the master grid."""

    name: str
    """What the layer is, e.g. ``"context"``, ``"lethal"``, ``"inflation"``."""
    values: NDArray[np.uint8]
    """(H, W) uint8 Nav2 values; 255 = no opinion about this cell."""
    combine: CombineRule = "maximum"
    """How the layer merges into the master grid (see the module docstring)."""

    def __post_init__(self) -> None:
        if self.combine not in COMBINE_RULES:
            raise ValueError(
                f"Layer '{self.name}' has combine rule '{self.combine}'; use one of "
                f"{', '.join(COMBINE_RULES)}."
            )
        v = np.asarray(self.values)
        if v.ndim != 2 or v.dtype != np.uint8:
            raise ValueError(
                f"Layer '{self.name}' values must be an (H, W) uint8 array; got {v.dtype} {v.shape}."
            )
        v = np.ascontiguousarray(v)
        v.setflags(write=False)
        object.__setattr__(self, "values", v)

    def update(self, master: NDArray[np.uint8]) -> None:
        """Merge this layer into ``master`` (H, W) uint8, in place, by its rule."""
        if master.shape != self.values.shape:
            raise ValueError(
                f"Layer '{self.name}' is {self.values.shape} but the master grid is {master.shape}."
            )
        layer = self.values
        has = layer != NO_INFORMATION
        unknown = master == NO_INFORMATION
        if self.combine == "overwrite":
            np.copyto(master, layer, where=has)
        elif self.combine == "maximum":
            np.copyto(master, np.maximum(master, layer), where=has & ~unknown)
            np.copyto(master, layer, where=has & unknown)
        else:
            graded = (master <= MAX_NON_OBSTACLE) & (layer <= MAX_NON_OBSTACLE)
            total = np.minimum(
                master.astype(np.int16) + layer.astype(np.int16), MAX_NON_OBSTACLE
            ).astype(np.uint8)
            obstacle = has & ~unknown & ~graded
            np.copyto(master, total, where=has & graded)
            # an obstacle on either side stays an obstacle (the larger of 253/254)
            np.copyto(master, np.maximum(master, layer), where=obstacle)
            np.copyto(master, layer, where=has & unknown)


def combine_layers(layers: Sequence[Layer], shape: tuple[int, int]) -> NDArray[np.uint8]:
    """The master grid: ``NO_INFORMATION`` everywhere, then each layer in order.

    Returns
    -------
    (H, W) uint8 Nav2 values.

    Examples
    --------
    >>> import numpy as np
    >>> base = Layer("base", np.array([[10, 10]], np.uint8), "overwrite")
    >>> extra = Layer("extra", np.array([[5, 250]], np.uint8), "add")
    >>> combine_layers([base, extra], (1, 2)).tolist()
    [[15, 252]]
    """
    master = np.full(shape, NO_INFORMATION, np.uint8)
    for layer in layers:
        layer.update(master)
    return master
