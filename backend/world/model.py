"""The terrain world: what is where, how high, what can be learned, what is impassable.

A :class:`World` is immutable and validated at construction, so every other
module can trust it. Arrays follow the grid convention of
:mod:`backend.world.grid`: row 0 is the top of the map (largest y).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.world.grid import Grid


@dataclass(frozen=True, eq=False)
class World:
    """A validated H x W terrain map.

    Examples
    --------
    >>> import numpy as np
    >>> w = World(classes=("grass", "tree"), labels=np.array([[0, 1]], np.uint8),
    ...           groups={"tree": ("tree",)})
    >>> w.shape, w.group_names
    ((1, 2), ('tree',))
    """

    classes: tuple[str, ...]
    """Ordered class names; ``labels`` holds indices into this."""
    labels: NDArray[np.uint8]
    """(H, W) uint8 class index per cell, row 0 = top (largest y)."""
    elevation: NDArray[np.float32] = None  # type: ignore[assignment]
    """(H, W) float32 ground height in metres; zeros when not given."""
    object_height: NDArray[np.float32] = None  # type: ignore[assignment]
    """(H, W) float32 height in metres of what stands on the cell (trees, walls...); >= 0."""
    groups: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    """Ordered learnable features: group name -> its classes. A class is in one group at most."""
    lethal: tuple[str, ...] = ()
    """Impassable classes."""
    resolution: float = 1.0
    """Metres per cell."""
    origin: tuple[float, float] = (0.0, 0.0)
    """(x, y) in metres of the lower-left corner."""
    name: str = ""
    attribution: str = ""
    """Credit owed for the data (e.g. "© OpenStreetMap contributors"); shown wherever the map is."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        classes = tuple(str(c) for c in self.classes)
        if not classes:
            raise ValueError("A world needs at least one terrain class.")
        if len(classes) > 256:
            raise ValueError(
                f"A world can have at most 256 classes (uint8 labels); got {len(classes)}."
            )
        dupes = sorted({c for c in classes if classes.count(c) > 1})
        if dupes:
            raise ValueError(f"Class names must be unique; repeated: {', '.join(dupes)}.")
        set_(self, "classes", classes)

        labels = np.asarray(self.labels)
        if labels.ndim != 2 or labels.size == 0:
            raise ValueError(
                f"labels must be a non-empty 2-D array (H x W); got shape {labels.shape}."
            )
        if not np.issubdtype(labels.dtype, np.integer):
            raise ValueError(f"labels must hold integer class indices; got dtype {labels.dtype}.")
        if labels.size and (labels.min() < 0 or labels.max() >= len(classes)):
            bad = np.argwhere((labels < 0) | (labels >= len(classes)))[0]
            raise ValueError(
                f"labels hold class index {int(labels[tuple(bad)])} at cell (row {bad[0]}, col {bad[1]}), "
                f"but there are only {len(classes)} classes (0..{len(classes) - 1})."
            )
        labels = np.ascontiguousarray(labels, dtype=np.uint8)
        set_(self, "labels", labels)
        shape = labels.shape

        for key in ("elevation", "object_height"):
            arr = getattr(self, key)
            arr = np.zeros(shape, np.float32) if arr is None else np.asarray(arr)
            if arr.shape != shape:
                raise ValueError(
                    f"{key} has shape {arr.shape} but labels have shape {shape}; they must agree."
                )
            if not np.issubdtype(arr.dtype, np.number):
                raise ValueError(f"{key} must be numeric; got dtype {arr.dtype}.")
            arr = np.ascontiguousarray(arr, dtype=np.float32)
            finite = np.isfinite(arr)
            if not finite.all():
                bad = np.argwhere(~finite)[0]
                raise ValueError(
                    f"{key} is not finite (NaN or infinite) at cell (row {bad[0]}, col {bad[1]})."
                )
            if key == "object_height" and (arr < 0).any():
                bad = np.argwhere(arr < 0)[0]
                raise ValueError(
                    f"object_height is negative ({arr[tuple(bad)]:g} m) at cell (row {bad[0]}, col {bad[1]}); "
                    "heights above ground must be >= 0."
                )
            arr.setflags(write=False)
            set_(self, key, arr)
        labels.setflags(write=False)

        known = set(classes)
        groups: dict[str, tuple[str, ...]] = {}
        owner: dict[str, str] = {}
        for gname, members in dict(self.groups).items():
            if isinstance(members, str):
                members = (members,)
            members = tuple(str(m) for m in members)
            if not members:
                raise ValueError(
                    f"Group '{gname}' is empty; a feature group needs at least one class."
                )
            for m in members:
                if m not in known:
                    raise ValueError(
                        f"Group '{gname}' names class '{m}', which is not one of the world's classes."
                    )
                if m in owner:
                    raise ValueError(
                        f"Class '{m}' is in both group '{owner[m]}' and group '{gname}'; "
                        "a class may belong to one group only."
                    )
                owner[m] = gname
            groups[str(gname)] = members
        set_(self, "groups", groups)

        lethal = tuple(dict.fromkeys(str(c) for c in self.lethal))
        for c in lethal:
            if c not in known:
                raise ValueError(f"Lethal class '{c}' is not one of the world's classes.")
        set_(self, "lethal", lethal)
        # The grid validates resolution and origin.
        grid = Grid(shape[0], shape[1], self.resolution, tuple(self.origin))  # type: ignore[arg-type]
        set_(self, "resolution", grid.resolution)
        set_(self, "origin", grid.origin)
        set_(self, "_grid", grid)

    # ------------------------------------------------------------------ geometry
    @property
    def grid(self) -> Grid:
        return self._grid  # type: ignore[attr-defined]

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W)."""
        return self.labels.shape

    @property
    def height(self) -> int:
        return int(self.labels.shape[0])

    @property
    def width(self) -> int:
        return int(self.labels.shape[1])

    @cached_property
    def surface(self) -> NDArray[np.float32]:
        """(H, W) float32 top of whatever is on the cell: elevation + object height."""
        s = self.elevation + self.object_height
        s.setflags(write=False)
        return s

    # ------------------------------------------------------------------ features
    @property
    def group_names(self) -> tuple[str, ...]:
        return tuple(self.groups)

    @property
    def n_groups(self) -> int:
        return len(self.groups)

    @cached_property
    def class_group(self) -> NDArray[np.int16]:
        """(n_classes,) int16 group index of each class, -1 for a class in no group."""
        out = np.full(len(self.classes), -1, np.int16)
        index = {c: i for i, c in enumerate(self.classes)}
        for g, members in enumerate(self.groups.values()):
            for m in members:
                out[index[m]] = g
        out.setflags(write=False)
        return out

    @cached_property
    def group_map(self) -> NDArray[np.int16]:
        """(H, W) int16 group index per cell, -1 where the cell's class is in no group."""
        m = self.class_group[self.labels]
        m.setflags(write=False)
        return m

    @cached_property
    def group_onehot(self) -> NDArray[np.float32]:
        """(H, W, G) float32 one-hot group vector per cell (all zeros for ungrouped cells)."""
        g = self.group_map
        out = np.zeros((*self.shape, self.n_groups), np.float32)
        rows, cols = np.nonzero(g >= 0)
        out[rows, cols, g[rows, cols]] = 1.0
        out.setflags(write=False)
        return out

    @cached_property
    def lethal_mask(self) -> NDArray[np.bool_]:
        """(H, W) bool: the cell's class is impassable."""
        is_lethal = np.array([c in self.lethal for c in self.classes], bool)
        m = is_lethal[self.labels]
        m.setflags(write=False)
        return m

    def class_index(self, name: str) -> int:
        try:
            return self.classes.index(name)
        except ValueError:
            raise ValueError(f"'{name}' is not one of the world's classes.") from None

    def class_shares(self) -> dict[str, float]:
        """Fraction of cells of each class, in class order."""
        counts = np.bincount(self.labels.ravel(), minlength=len(self.classes))
        total = float(self.labels.size)
        return {c: float(n) / total for c, n in zip(self.classes, counts, strict=True)}

    # ------------------------------------------------------------------ identity
    @cached_property
    def fingerprint(self) -> str:
        """A content hash: equal for worlds with equal arrays and metadata (cache key)."""
        h = hashlib.sha256()
        meta = {
            "classes": self.classes,
            "groups": self.groups,
            "lethal": self.lethal,
            "resolution": self.resolution,
            "origin": self.origin,
            "shape": self.shape,
        }
        h.update(json.dumps(meta, sort_keys=True).encode())
        for arr in (self.labels, self.elevation, self.object_height):
            h.update(arr.tobytes())
        return h.hexdigest()[:32]

    def summary(self) -> dict[str, Any]:
        """The scene summary fields of the API (without the id)."""
        return {
            "name": self.name,
            "width": self.width,
            "height": self.height,
            "resolution": self.resolution,
            "origin": list(self.origin),
            "classes": list(self.classes),
            "groups": {k: list(v) for k, v in self.groups.items()},
            "lethal": list(self.lethal),
            "attribution": self.attribution,
        }

    def replace(self, **changes: Any) -> World:
        """A copy with some fields changed (validated again)."""
        fields: dict[str, Any] = {
            "classes": self.classes,
            "labels": self.labels,
            "elevation": self.elevation,
            "object_height": self.object_height,
            "groups": self.groups,
            "lethal": self.lethal,
            "resolution": self.resolution,
            "origin": self.origin,
            "name": self.name,
            "attribution": self.attribution,
        }
        fields.update(changes)
        return World(**fields)

    def crop(self, row0: int, row1: int, col0: int, col1: int) -> World:
        """The sub-world of rows [row0, row1) and columns [col0, col1), origin moved to match."""
        ox, oy = self.origin
        res = self.resolution
        new_origin = (ox + col0 * res, oy + (self.height - row1) * res)
        sl = (slice(row0, row1), slice(col0, col1))
        return self.replace(
            labels=self.labels[sl],
            elevation=self.elevation[sl],
            object_height=self.object_height[sl],
            origin=new_origin,
        )
