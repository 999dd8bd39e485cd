"""What endpoints depend on: the runtime, a database session, the admin and session tokens."""

from __future__ import annotations

import hmac
from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import APIKeyHeader, HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from backend.config import Settings
from backend.services.errors import UnauthorizedError
from backend.services.runtime import Runtime

_bearer = HTTPBearer(auto_error=False, description="The admin token (STEALTHNAV_ADMIN_TOKEN).")
_session_token = APIKeyHeader(
    name="X-Session-Token",
    auto_error=False,
    description="The token returned when the labelling session was created.",
)


def get_runtime(request: Request) -> Runtime:
    return request.app.state.runtime


RuntimeDep = Annotated[Runtime, Depends(get_runtime)]


def get_app_settings(runtime: RuntimeDep) -> Settings:
    return runtime.settings


SettingsDep = Annotated[Settings, Depends(get_app_settings)]


def get_db(runtime: RuntimeDep) -> Iterator[Session]:
    """One database session per request, closed (and rolled back if unfinished) after it."""
    with runtime.session_factory() as db:
        yield db


DbDep = Annotated[Session, Depends(get_db)]


def require_admin(
    runtime: RuntimeDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """401 unless ``Authorization: Bearer <admin token>`` is given."""
    if credentials is None or credentials.scheme.lower() != "bearer":
        raise UnauthorizedError(
            "This endpoint is for admins: send 'Authorization: Bearer <admin token>'."
        )
    if not hmac.compare_digest(credentials.credentials.encode(), runtime.admin_token.encode()):
        raise UnauthorizedError("The admin token is wrong.")


AdminDep = Annotated[None, Depends(require_admin)]


def admin_given(
    runtime: RuntimeDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> bool:
    """Whether the admin token was sent (an endpoint open to all that admins may do more on);
    a wrong one is a 401 all the same."""
    if credentials is None:
        return False
    require_admin(runtime, credentials)
    return True


IsAdminDep = Annotated[bool, Depends(admin_given)]


def require_admin_for_uploads(
    runtime: RuntimeDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """401 without the admin token when the server keeps uploads to admins
    (``uploads_admin_only``); anyone may upload otherwise."""
    if runtime.settings.uploads_admin_only:
        require_admin(runtime, credentials)


UploadDep = Annotated[None, Depends(require_admin_for_uploads)]

SessionTokenDep = Annotated[str | None, Depends(_session_token)]
