"""Is the service up (and its database reachable)?"""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import text

from backend import __version__
from backend.api.deps import DbDep
from backend.api.schemas.health import HealthPublic

router = APIRouter(prefix="/health", tags=["health"])


@router.get("", response_model=HealthPublic, summary="Health check")
def health(db: DbDep) -> HealthPublic:
    db.execute(text("SELECT 1"))
    return HealthPublic(status="ok", version=__version__)
