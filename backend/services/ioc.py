"""IOC fits: weights learned from driven or drawn demonstrations (the baseline)."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.services import scenes
from backend.services.errors import stored_row
from backend.store.models import IocFitRow, SceneRow, as_utc

# A request waits for its fit; this bounds the wait (the fit then stops, not converged).
FIT_TIME_LIMIT_S = 60.0


def fit_summary(row: IocFitRow, group_names: Sequence[str]) -> dict[str, Any]:
    return {
        "id": row.id,
        "scene_id": row.scene_id,
        "mode": row.mode,
        "weights": dict(zip(group_names, row.weights, strict=True)),
        "iterations": row.iterations,
        "log_likelihood": row.log_likelihood,
        "created_at": _in_utc(row.created_at),
    }


def _in_utc(value: datetime | None) -> datetime | None:
    """A stored time in UTC whatever the database session's zone, so a fit reads back the same."""
    aware = as_utc(value)
    return None if aware is None else aware.astimezone(UTC)


def create_fit(
    db: Session,
    *,
    scene_id: str,
    mode: str,
    demonstrations: Sequence[Sequence[Sequence[float]]],
    adversary: Sequence[float] | None = None,
) -> dict[str, Any]:
    """Fit MaxEnt IOC weights to ``demonstrations`` ([[x, y], ...] each) and store them.

    Raises ``ValueError`` for a concealment fit without an adversary, a point off the
    map, or a demonstration the fit cannot use (the IOC's own message).
    """
    from backend.ioc import fit_ioc

    world = scenes.get_world(db, scene_id)
    gamma = None
    if mode == "concealment":
        if adversary is None:
            raise ValueError(
                "A concealment fit needs the adversary [x, y] the demonstrations hid from."
            )
    if adversary is not None:
        vis = scenes.visibility_layers(
            db, world, scenes.VisibilityParams(adversary=(adversary[0], adversary[1]))
        )
        gamma = vis.gamma if mode == "concealment" else None
    demos = []
    for k, demo in enumerate(demonstrations):
        pts = np.asarray(demo, np.float64).reshape(-1, 2)
        if len(pts) < 2:
            raise ValueError(
                f"Demonstration {k} has {len(pts)} point; a demonstration needs a start and a goal."
            )
        for p in (pts[0], pts[-1]):
            scenes.check_point(world, p.tolist(), f"point of demonstration {k}")
        demos.append(pts)
    fit = fit_ioc(world, demos, mode, gamma, frame="points", time_limit=FIT_TIME_LIMIT_S)
    row = IocFitRow(
        scene_id=scene_id,
        mode=mode,
        adversary_x=None if adversary is None else float(adversary[0]),
        adversary_y=None if adversary is None else float(adversary[1]),
        demonstrations=[d.round(4).tolist() for d in demos],
        weights=[float(v) for v in fit.weights],
        iterations=int(fit.iterations),
        log_likelihood=float(fit.log_likelihood),
    )
    db.add(row)
    db.commit()
    return fit_summary(row, world.group_names)


def get_fit(db: Session, fit_id: str) -> dict[str, Any]:
    row = stored_row(db, IocFitRow, fit_id, f"There is no IOC fit '{fit_id}'.")
    return fit_summary(row, scenes.get_world(db, row.scene_id).group_names)


def list_fits(db: Session, scene_id: str | None = None) -> list[dict[str, Any]]:
    """Every IOC fit (of ``scene_id`` when given), newest first.

    The weights are named by the scene row's groups (the order every weight vector
    of that scene uses), so no world is loaded. An unknown ``scene_id`` is a
    :class:`NotFoundError`, not an empty list, so that a typo is not mistaken for
    "no fit yet".
    """
    query = (
        select(IocFitRow, SceneRow.groups)
        .join(SceneRow, SceneRow.id == IocFitRow.scene_id)
        .order_by(IocFitRow.created_at.desc(), IocFitRow.id.desc())
    )
    if scene_id is not None:
        scenes.get_scene(db, scene_id)
        query = query.where(IocFitRow.scene_id == scene_id)
    return [fit_summary(row, list(groups)) for row, groups in db.execute(query)]
