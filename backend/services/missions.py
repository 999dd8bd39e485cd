"""Missions: the optimal path between a start and a goal over a costmap, and its metrics.

Also the question asked before planning: may the robot stand at these points?
(:func:`check_points`, the same checks planning makes on its start and goal.)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from concurrent.futures import Future
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy.orm import Session

from backend.services import costmaps, scenes
from backend.services.runtime import Runtime, runtime_of
from backend.store.models import MissionRow
from backend.world import World

if TYPE_CHECKING:
    from backend.planning import Costmap


def plan_mission(
    db: Session,
    *,
    scene_id: str,
    start: Sequence[float],
    goal: Sequence[float],
    costmap_id: str | None = None,
    fields: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Plan on costmap ``costmap_id``, or on a new one built from ``fields``; store the mission.

    ``unconcealed_fraction`` is measured against the costmap's adversary (None without
    one). Raises ``ValueError`` (``PlanningError``) naming why when the start or goal is
    unusable or the goal unreachable.
    """
    from backend.planning import path_metrics, plan_path

    world = scenes.get_world(db, scene_id)
    if costmap_id is not None:
        row = costmaps.get_costmap_row(db, costmap_id)
        if row.scene_id != scene_id:
            raise ValueError(
                f"Costmap '{costmap_id}' was built on scene '{row.scene_id}', not on scene "
                f"'{scene_id}'; plan on that scene or build a costmap for this one."
            )
    else:
        row = costmaps.create_costmap(db, scene_id=scene_id, fields=fields or {})
    costmap = costmaps.load_costmap(db, row)
    path = plan_path(costmap, list(start), list(goal))
    visible = None
    if row.adversary_x is not None:
        visible = scenes.visibility_layers(
            db,
            world,
            scenes.VisibilityParams(adversary=(row.adversary_x, row.adversary_y)),  # type: ignore[arg-type]
        ).visible
    metrics = path_metrics(world, path.cells, costmap=costmap, visible=visible)
    points = np.asarray(path.points, np.float64).round(4).tolist()
    unconcealed = metrics.get("unconcealed_fraction")
    mission = MissionRow(
        scene_id=scene_id,
        costmap_id=row.id,
        start_x=float(start[0]),
        start_y=float(start[1]),
        goal_x=float(goal[0]),
        goal_y=float(goal[1]),
        path=points,
        length_m=float(path.length_m),
        unconcealed_fraction=None if unconcealed is None else float(unconcealed),
        cost=float(path.cost),
        failure=metrics.get("failure"),
        planning_ms=float(path.planning_ms),
    )
    db.add(mission)
    db.commit()
    adversary = None if row.adversary_x is None else (row.adversary_x, row.adversary_y)
    push_to_live_viewer(
        runtime_of(db),
        world,
        costmap,
        points,
        start=(float(start[0]), float(start[1])),
        goal=(float(goal[0]), float(goal[1])),
        adversary=adversary,  # type: ignore[arg-type]
        title=f"mission {mission.id}",
    )
    return {
        "path": points,
        "length_m": mission.length_m,
        "unconcealed_fraction": mission.unconcealed_fraction,
        "cost": mission.cost,
        "failure": mission.failure,
        "planning_ms": mission.planning_ms,
        "mission_id": mission.id,
        "costmap_id": row.id,
    }


def check_points(
    db: Session,
    *,
    scene_id: str,
    points: Mapping[str, Sequence[float]],
    inflation: Mapping[str, float] | None = None,
    connect: Sequence[tuple[str, str]] = (),
) -> dict[str, Any]:
    """Whether the robot may stand at each named [x, y]: ``{"ok", "problems": {name: sentence}}``.

    The checks are planning's own (:meth:`backend.planning.Costmap.check_point`) on
    the scene's obstacles-only costmap with ``inflation`` (default: the Warthog's):
    off the map, inside an obstacle, within the inscribed radius of one. Each pair
    ``(a, b)`` of ``connect`` whose points both pass is also planned from a to b on
    that costmap; an unreachable one is a problem named ``"a->b"``. The costmap is
    kept per world and inflation, so repeated questions cost a lookup. Raises
    ``NotFoundError`` for an unknown scene and ``ValueError`` for inflation
    parameters that do not fit together or a pair naming no given point.
    """
    from backend.planning import InflationParams, PlanningError, build_costmap, plan_path

    for pair in connect:
        for name in pair:
            if name not in points:
                raise ValueError(
                    f"connect names '{name}', which is not one of the points "
                    f"({', '.join(points)}); name only points you give."
                )
    world = scenes.get_world(db, scene_id)
    params = InflationParams(**{k: float(v) for k, v in (inflation or {}).items()})
    key = ("passability", world.fingerprint, params)
    costmap = runtime_of(db).costmaps.get_or_make(
        key, lambda: build_costmap(world, inflation=params)
    )
    problems: dict[str, str] = {}
    for name, point in points.items():
        try:
            costmap.check_point(list(point), name)
        except PlanningError as exc:
            problems[name] = str(exc)
    for a, b in connect:
        if a in problems or b in problems:
            continue  # already said why; a path from or to there means nothing
        try:
            plan_path(costmap, list(points[a]), list(points[b]))
        except PlanningError as exc:
            problems[f"{a}->{b}"] = str(exc)
    return {"ok": not problems, "problems": problems}


def push_to_live_viewer(
    runtime: Runtime,
    world: World,
    costmap: Costmap,
    path: Sequence[Sequence[float]],
    *,
    start: tuple[float, float],
    goal: tuple[float, float],
    adversary: tuple[float, float] | None,
    title: str,
) -> Future[None] | None:
    """Show a planned mission in the app's live viewer, if one runs; its future, or None.

    The costmap image is rendered and sent on the viewer's own thread
    (:class:`backend.services.runtime.ViewerPushes`), never on the request's; a
    failure there is logged, not raised. A path of one point (start = goal) is
    shown as a two-point path on the spot.
    """
    viewer = runtime.live_viewer
    show = getattr(viewer, "show_path", None)
    if not callable(show):
        return None
    points = [list(p) for p in path] or [list(start)]
    if len(points) == 1:
        points = points * 2

    def work() -> None:
        from backend.planning.export import render_costmap

        show(
            world,
            np.asarray(points, np.float64),
            start=start,
            goal=goal,
            adversary=adversary,
            costmap=render_costmap(costmap),
            title=title,
        )

    return runtime.viewer_pushes.submit(work)
