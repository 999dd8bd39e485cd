"""IOC: fit weights to demonstrations (the baseline), and read a fit back."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from backend.api.deps import DbDep
from backend.api.schemas.common import error_responses
from backend.api.schemas.costmaps import IocCreate, IocPublic
from backend.services import ioc

router = APIRouter(prefix="/ioc", tags=["ioc"])


@router.post(
    "",
    status_code=201,
    response_model=IocPublic,
    summary="Fit max-entropy IOC weights to demonstrations",
    responses=error_responses(400, 404),
)
def create_fit(body: IocCreate, db: DbDep) -> dict[str, Any]:
    return ioc.create_fit(
        db,
        scene_id=body.scene_id,
        mode=body.mode,
        demonstrations=body.demonstrations,
        adversary=body.adversary,
    )


@router.get(
    "/{fit_id}",
    response_model=IocPublic,
    summary="An IOC fit's weights",
    responses=error_responses(404),
)
def get_fit(fit_id: str, db: DbDep) -> dict[str, Any]:
    return ioc.get_fit(db, fit_id)
