"""The inflation layer: Nav2's exponential cost decay around obstacles.

Nav2's ``InflationLayer`` (after Marder-Eppstein et al., "The Office Marathon",
ICRA 2010) gives every cell a cost from its distance ``d`` to the nearest
lethal cell: lethal at ``d = 0``, inscribed within the robot's inscribed
radius (any robot pose centred there touches the obstacle), then
``252 * exp(-cost_scaling_factor * (d - inscribed_radius))`` out to the
inflation radius, nothing beyond. The thesis had no inflation and its robot
got stuck against obstacles; the decay keeps paths off them.

``d`` is the Euclidean distance in metres between cell centres
(``scipy.ndimage.distance_transform_edt``), and the decayed cost is truncated
to an integer as Nav2 does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import distance_transform_edt

from backend.planning.costs import FREE, INSCRIBED, LETHAL, MAX_NON_OBSTACLE

WARTHOG_LENGTH_M = 1.52
"""Clearpath Warthog UGV, overall length in metres."""
WARTHOG_WIDTH_M = 1.38
"""Clearpath Warthog UGV, overall width in metres."""
WARTHOG_INSCRIBED_RADIUS_M = WARTHOG_WIDTH_M / 2
"""Radius of the largest circle inside the footprint: half the width, 0.69 m."""
WARTHOG_CIRCUMSCRIBED_RADIUS_M = math.hypot(WARTHOG_LENGTH_M / 2, WARTHOG_WIDTH_M / 2)
"""Radius of the smallest circle around the footprint: half the diagonal, about 1.03 m.

A cell closer than this to an obstacle may collide for some headings; the
default inflation radius (2.5 m) reaches well beyond it.
"""


@dataclass(frozen=True)
class InflationParams:
    """Nav2 inflation-layer parameters; the defaults are for the Clearpath Warthog."""

    inscribed_radius: float = WARTHOG_INSCRIBED_RADIUS_M
    """Metres: cells this close to an obstacle are INSCRIBED (253), impassable."""
    inflation_radius: float = 2.5
    """Metres: the decaying cost reaches this far from an obstacle."""
    cost_scaling_factor: float = 3.0
    """Per metre: how fast the cost falls beyond the inscribed radius."""

    def __post_init__(self) -> None:
        for name in ("inscribed_radius", "inflation_radius", "cost_scaling_factor"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"Inflation {name} must be a finite number >= 0; got {v!r}.")
        if self.inflation_radius < self.inscribed_radius:
            raise ValueError(
                f"The inflation radius ({self.inflation_radius:g} m) must be at least the "
                f"inscribed radius ({self.inscribed_radius:g} m)."
            )


def obstacle_distance(lethal: NDArray[np.bool_], resolution: float) -> NDArray[np.float64]:
    """Distance in metres from each cell centre to the nearest lethal cell centre.

    Parameters
    ----------
    lethal
        (H, W) bool obstacle mask.

    Returns
    -------
    (H, W) float64; 0 on lethal cells, ``inf`` everywhere when there are none.
    """
    mask = np.asarray(lethal, dtype=bool)
    if not mask.any():
        return np.full(mask.shape, np.inf)
    return np.asarray(distance_transform_edt(~mask, sampling=resolution), dtype=np.float64)


def inflation_values(
    distance: NDArray[np.float64], params: InflationParams = InflationParams()
) -> NDArray[np.uint8]:
    """Nav2 inflation costs from obstacle distances in metres.

    Returns
    -------
    (H, W) uint8: 254 at d = 0, 253 for d <= inscribed radius, ``floor(252 *
    exp(-k (d - r_in)))`` for r_in < d <= inflation radius, 0 beyond.

    Examples
    --------
    >>> import numpy as np
    >>> inflation_values(np.array([[0.0, 0.5, 1.0, 3.0]])).tolist()
    [[254, 253, 99, 0]]
    """
    d = np.asarray(distance, dtype=np.float64)
    out = np.full(d.shape, FREE, np.uint8)
    ring = (d > params.inscribed_radius) & (d <= params.inflation_radius)
    decay = MAX_NON_OBSTACLE * np.exp(
        -params.cost_scaling_factor * (d[ring] - params.inscribed_radius)
    )
    out[ring] = np.floor(decay).astype(np.uint8)
    out[d <= params.inscribed_radius] = INSCRIBED
    out[d <= 0.0] = LETHAL
    return out
