"""May the robot stand here? The one passability rule and its one message.

A point is refused when it is off the map, inside an obstacle (a lethal
cell) or a keep-out zone, within the robot's inscribed radius of one (any pose
of the footprint centred there touches it: Nav2's INSCRIBED cost), or on an
unknown cell. The
planner checks its start and goal with :func:`check_standing` (through
:meth:`backend.planning.Costmap.check_point`), candidate generation checks a
labelling session's start and goal with it, and the services ask it before
they make anything, so every caller refuses the same point with the same
sentence.

:func:`standing_values` is the footprint's own layer (lethal, inscribed,
free) for a world and an inscribed radius, for callers without a costmap;
:func:`connected` says whether a drive between two cells exists on it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from backend.planning.costs import INSCRIBED, LETHAL, NO_INFORMATION
from backend.planning.inflation import (
    WARTHOG_INSCRIBED_RADIUS_M,
    InflationParams,
    inflation_values,
    obstacle_distance,
)
from backend.planning.keepout import KeepoutZone, nearest_zone
from backend.planning.search import PlanningError
from backend.world import Grid, World


def standing_values(
    world: World, inscribed_radius: float = WARTHOG_INSCRIBED_RADIUS_M
) -> NDArray[np.uint8]:
    """(H, W) uint8 Nav2 values of where the robot may stand: 254 lethal, 253 inscribed, 0 free.

    The inflation layer's own rule (:func:`~backend.planning.inflation.inflation_values`)
    with no decay beyond the inscribed radius.

    Examples
    --------
    >>> import numpy as np
    >>> labels = np.zeros((1, 4), np.uint8); labels[0, 0] = 1
    >>> w = World(classes=("grass", "wall"), labels=labels, lethal=("wall",), resolution=0.5)
    >>> standing_values(w, inscribed_radius=0.6).tolist()
    [[254, 253, 0, 0]]
    """
    radius = float(inscribed_radius)
    params = InflationParams(inscribed_radius=radius, inflation_radius=radius)
    return inflation_values(obstacle_distance(world.lethal_mask, world.resolution), params)


def connected(
    values: NDArray[np.uint8],
    a: Sequence[int] | NDArray[np.integer],
    b: Sequence[int] | NDArray[np.integer],
) -> bool:
    """Whether the robot can drive from cell ``a`` to cell ``b`` (row, col) over ``values``.

    Both must lie in one region of cells below INSCRIBED joined through their sides:
    the planner's 8-connected moves without corner cutting reach exactly these.

    Examples
    --------
    >>> import numpy as np
    >>> values = np.zeros((3, 3), np.uint8); values[:, 1] = 254
    >>> connected(values, (0, 0), (2, 0)), connected(values, (0, 0), (0, 2))
    (True, False)
    """
    regions, _ = ndimage.label(np.asarray(values) < INSCRIBED)
    ra, rb = regions[int(a[0]), int(a[1])], regions[int(b[0]), int(b[1])]
    return bool(ra != 0 and ra == rb)


def check_standing(
    grid: Grid,
    values: NDArray[np.uint8],
    point: ArrayLike,
    what: str,
    *,
    inscribed_radius: float,
    world: World | None = None,
    keepout: Sequence[KeepoutZone] = (),
    keepout_index: NDArray[np.int32] | None = None,
) -> tuple[int, int]:
    """The (row, col) cell of the [x, y] ``what`` ("start", "goal"...), if the robot may stand there.

    Parameters
    ----------
    grid
        The map's grid.
    values
        (H, W) uint8 Nav2 values: a costmap's, or :func:`standing_values`.
    point
        [x, y] metres.
    what
        The point's name in the message.
    inscribed_radius
        The robot's, in metres (named in the message).
    world
        Names the obstacle's class in the message when given.
    keepout, keepout_index
        The keep-out zones whose cells are lethal in ``values``, and the (H, W) index of
        the zone holding each cell (-1 elsewhere): the message names the zone.

    Raises
    ------
    PlanningError
        Off the map, inside an obstacle or a keep-out zone, within the inscribed radius
        of one, or on an unknown cell; one sentence naming the point, its cell and why.

    Examples
    --------
    >>> import numpy as np
    >>> labels = np.zeros((1, 4), np.uint8); labels[0, 0] = 1
    >>> w = World(classes=("grass", "wall"), labels=labels, lethal=("wall",), resolution=0.5)
    >>> values = standing_values(w, 0.6)
    >>> check_standing(w.grid, values, [1.25, 0.25], "goal", inscribed_radius=0.6)
    (0, 2)
    >>> check_standing(w.grid, values, [0.25, 0.25], "start", inscribed_radius=0.6, world=w)
    Traceback (most recent call last):
    ...
    backend.planning.search.PlanningError: The start [0.25, 0.25] (cell row 0, col 0) is inside an obstacle (wall); move it onto free ground.
    """
    try:
        r, c = grid.cell_of(point, what)
    except ValueError as exc:
        raise PlanningError(str(exc)) from None
    x, y = (float(v) for v in np.asarray(point, dtype=np.float64).reshape(-1))
    v = int(values[r, c])
    where = f"The {what} [{x:g}, {y:g}] (cell row {r}, col {c})"
    world_lethal = world is not None and bool(world.lethal_mask[r, c])
    zone = next((z for z in keepout if z.contains([[x, y]])[0]), None)
    if zone is None and v == LETHAL and not world_lethal and keepout_index is not None:
        k = int(keepout_index[r, c])
        zone = keepout[k] if k >= 0 else None
    if zone is not None:
        raise PlanningError(
            f"{where} is inside keep-out zone '{zone.name}'; move it out of the zone."
        )
    if v == LETHAL:
        obstacle = "an obstacle"
        if world is not None and world_lethal:
            obstacle = f"an obstacle ({world.classes[world.labels[r, c]]})"
        raise PlanningError(f"{where} is inside {obstacle}; move it onto free ground.")
    if v == INSCRIBED:
        near = "an obstacle"
        if keepout_index is not None:
            zone = nearest_zone(keepout, keepout_index, grid, (r, c), inscribed_radius)
            if zone is not None:
                near = f"keep-out zone '{zone.name}'"
        raise PlanningError(
            f"{where} is within the robot's inscribed radius ({inscribed_radius:g} m) of "
            f"{near}; the robot would touch it there, so move it away."
        )
    if v == NO_INFORMATION:
        raise PlanningError(f"{where} is on an unknown cell; move it onto mapped ground.")
    return r, c
