"""Plane geometry of polygon rings, shared by the map readers and the keep-out zones."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def signed_area(ring: NDArray[np.float64]) -> float:
    """Shoelace area of the closed ring ``ring`` (N, 2), positive when counter-clockwise.

    Examples
    --------
    >>> signed_area(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]))
    2.0
    """
    # about the first vertex: far from the origin, the products would lose the area
    x, y = ring[:, 0] - ring[0, 0], ring[:, 1] - ring[0, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
