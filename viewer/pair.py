"""Two contrasting candidate trajectories between a start and a goal, for a scene to show.

Used where there is no labelling session to take a pair from (``stealthnav
render-query``, the viewer benchmark): the planner's optimal paths over two
traversability costmaps, one for a driver who wants open, fast ground and one
for a driver who keeps to tree and bush cover. Both are real plans over the
world's costmap (lethal cells, inflation), so they avoid obstacles the way a
session's candidates do.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from backend.planning import PlanningError, build_costmap, plan_path
from backend.world import World

OPEN_GROUND = {
    "road": 1.0,
    "grass": 0.7,
    "sand": 0.5,
    "rock": 0.2,
    "tree_bush": -0.6,
    "water": -1.0,
}
"""Weights of a driver who wants fast, open ground (groups absent from a world are ignored)."""
UNDER_COVER = {"tree_bush": 1.0, "grass": 0.1, "road": 0.0, "sand": 0.0, "rock": 0.0, "water": -1.0}
"""Weights of a driver who keeps to tree and bush cover."""


def plan_pair(
    world: World, start: tuple[float, float], goal: tuple[float, float]
) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[str, str]]:
    """(N, 2) and (M, 2) [x, y] paths from ``start`` to ``goal``, and their names.

    Raises ``PlanningError`` (a ``ValueError``) naming the point when the start or
    goal is off the map, in an obstacle, or the goal cannot be reached.
    """
    paths = []
    for weights in (OPEN_GROUND, UNDER_COVER):
        w = {g: weights.get(g, 0.0) for g in world.group_names}
        if len(set(w.values())) < 2:
            raise PlanningError(
                "The world's groups give no contrast between open ground and cover "
                f"({', '.join(world.group_names) or 'no groups'}); two candidates need "
                "groups named like the demo world's (road, grass, tree_bush, water...)."
            )
        costmap = build_costmap(world, traversability=w)
        paths.append(plan_path(costmap, start, goal).points)
    return paths[0], paths[1], ("open ground", "under cover")
