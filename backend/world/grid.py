"""The map grid and its one coordinate convention (ROS map_server).

``origin`` is the (x, y) in metres of the lower-left corner of the grid; x grows
with the column and y grows *upwards*, so image row 0 is the top (largest y).
Cell (row, col) has its centre at::

    x = ox + (col + 0.5) * res
    y = oy + (H - row - 0.5) * res

Every other module converts between metres and cells through :class:`Grid`;
nothing else re-derives this.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

MIN_RESOLUTION = 0.001
"""The finest cell side a grid accepts, metres."""


@dataclass(frozen=True)
class Grid:
    """A ``height`` x ``width`` grid of square cells of side ``resolution`` metres.

    Examples
    --------
    >>> g = Grid(height=4, width=8, resolution=0.5, origin=(10.0, 20.0))
    >>> g.cell_to_world(0, 0)
    (10.25, 21.75)
    >>> g.world_to_cell(10.25, 21.75)
    (0, 0)
    """

    height: int
    width: int
    resolution: float = 1.0
    origin: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if self.height <= 0 or self.width <= 0:
            raise ValueError(
                f"A grid needs at least one cell a side; got {self.height} x {self.width}."
            )
        # Below a millimetre a cell is no map, and the sight lines' steps underflow to 0 m.
        if not np.isfinite(self.resolution) or self.resolution < MIN_RESOLUTION:
            raise ValueError(
                "The resolution must be a positive number of metres per cell, at least "
                f"{MIN_RESOLUTION}; got {self.resolution}."
            )
        if len(self.origin) != 2 or not all(np.isfinite(v) for v in self.origin):
            raise ValueError(f"The origin must be two finite numbers (x, y); got {self.origin}.")
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))
        object.__setattr__(self, "resolution", float(self.resolution))

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W)."""
        return (self.height, self.width)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the whole grid in metres."""
        ox, oy = self.origin
        return (ox, ox + self.width * self.resolution, oy, oy + self.height * self.resolution)

    def cell_to_world(self, row: ArrayLike, col: ArrayLike) -> tuple:
        """Centre (x, y) in metres of cell (row, col); scalars or arrays."""
        r = np.asarray(row, dtype=np.float64)
        c = np.asarray(col, dtype=np.float64)
        ox, oy = self.origin
        x = ox + (c + 0.5) * self.resolution
        y = oy + (self.height - r - 0.5) * self.resolution
        if x.ndim == 0:
            return (float(x), float(y))
        return (x, y)

    def world_to_cell(self, x: ArrayLike, y: ArrayLike) -> tuple:
        """Cell (row, col) containing the point (x, y); may lie off the grid (see ``contains``)."""
        ox, oy = self.origin
        c = np.floor((np.asarray(x, dtype=np.float64) - ox) / self.resolution).astype(np.int64)
        r = (
            self.height
            - 1
            - np.floor((np.asarray(y, dtype=np.float64) - oy) / self.resolution).astype(np.int64)
        )
        if c.ndim == 0:
            return (int(r), int(c))
        return (r, c)

    def world_to_pixel(self, x: ArrayLike, y: ArrayLike) -> tuple:
        """Continuous image coordinates (u, v) of (x, y): u = column, v = row, (0, 0) = top-left corner.

        The cell (row, col) covers ``col <= u < col + 1`` and ``row <= v < row + 1``; rasterisers
        and drawings on the map image use this.
        """
        ox, oy = self.origin
        u = (np.asarray(x, dtype=np.float64) - ox) / self.resolution
        v = self.height - (np.asarray(y, dtype=np.float64) - oy) / self.resolution
        if u.ndim == 0:
            return (float(u), float(v))
        return (u, v)

    def cells_to_points(self, cells: ArrayLike) -> NDArray[np.float64]:
        """(N, 2) [row, col] cells -> (N, 2) [x, y] centres in metres."""
        rc = np.asarray(cells).reshape(-1, 2)
        x, y = self.cell_to_world(rc[:, 0], rc[:, 1])
        return np.stack([np.asarray(x), np.asarray(y)], axis=1)

    def points_to_cells(self, points: ArrayLike) -> NDArray[np.int64]:
        """(N, 2) [x, y] in metres -> (N, 2) [row, col] cells (may lie off the grid)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        r, c = self.world_to_cell(p[:, 0], p[:, 1])
        return np.stack([np.asarray(r), np.asarray(c)], axis=1).astype(np.int64)

    def contains_cell(self, row: int, col: int) -> bool:
        return 0 <= row < self.height and 0 <= col < self.width

    def contains(self, x: float, y: float) -> bool:
        """Whether the point (x, y) in metres lies on the grid."""
        x_min, x_max, y_min, y_max = self.extent
        return bool(x_min <= x < x_max and y_min <= y < y_max)

    def cell_of(self, point: ArrayLike, what: str = "point") -> tuple[int, int]:
        """The cell of an [x, y] point, or ``ValueError`` naming ``what`` if it is off the map."""
        p = np.asarray(point, dtype=np.float64).reshape(-1)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise ValueError(f"The {what} must be two finite numbers [x, y]; got {point!r}.")
        if not self.contains(p[0], p[1]):
            x_min, x_max, y_min, y_max = self.extent
            raise ValueError(
                f"The {what} [{p[0]:g}, {p[1]:g}] is off the map, which spans "
                f"x {x_min:g}..{x_max:g} m and y {y_min:g}..{y_max:g} m."
            )
        return self.world_to_cell(p[0], p[1])
