"""The FastAPI app of a runtime: every router under ``/api``, the viewer's routes, the static
pages, error handling, the request log (:mod:`backend.api.logs`) and the body-size guard.

``create_api(runtime, lifespan=...)`` builds it; :func:`backend.app.create_app`
composes it with the runtime and what starts and stops with it. Routers live one
per resource in ``backend.api.routes``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager
from pathlib import PurePosixPath
from typing import Any

from fastapi import APIRouter, FastAPI
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles

from backend import __version__
from backend.api.errors import install_error_handlers
from backend.api.logs import RequestLog
from backend.api.routes import (
    costmaps,
    health,
    ioc,
    metrics,
    missions,
    pages,
    plan,
    queries,
    scenes,
    sessions,
    viewer,
)
from backend.services.runtime import Runtime

UPLOAD_OVERHEAD_BYTES = 1 << 20
"""Room for multipart headers and form fields on top of the largest scene file."""

DESCRIPTION = """
Learn how a ground robot should value terrain from an expert's pairwise
preferences, and plan missions with what it learned.

Points are `[x, y]` metres in the map frame. Errors are `{"detail": "..."}`:
404 unknown id, 422 a body that does not fit the schema, 400 a request the
domain refuses, 401 a missing or wrong token, 409 a conflicting repeat.
Admin endpoints need `Authorization: Bearer <admin token>`; changing a
labelling session needs its `X-Session-Token`.
"""

TAGS = [
    {"name": "health", "description": "Is the service up."},
    {"name": "scenes", "description": "Worlds: demo, upload, map image, visibility."},
    {"name": "sessions", "description": "Labelling sessions: queries, answers, undo, weights."},
    {"name": "queries", "description": "One query by id."},
    {"name": "costmaps", "description": "Nav2 costmaps from learned or given weights."},
    {"name": "plan", "description": "Missions: a path and its metrics over a costmap."},
    {"name": "ioc", "description": "The demonstration baseline (max-entropy IOC)."},
]


class PageFiles(StaticFiles):
    """The pages' files under ``/static``: the Python that makes them a package is not one."""

    def lookup_path(self, path: str) -> tuple[str, os.stat_result | None]:
        parts = PurePosixPath(path).parts
        if any(p.startswith("__") for p in parts) or path.endswith((".py", ".pyc")):
            return "", None
        return super().lookup_path(path)


class BodySizeGuard:
    """Refuse a request body over ``limit`` bytes with the API's own 413 ``{"detail": ...}``.

    A declared length over the limit is refused before any of the body is read; a
    body without one (chunked) is cut off as soon as it passes the limit, so a huge
    upload never fills the disk.
    """

    def __init__(self, app: Any, limit: int) -> None:
        self.app = app
        self.limit = limit

    def _refusal(self) -> JSONResponse:
        return JSONResponse(
            {
                "detail": f"The request body is larger than the {self.limit / 1e6:g} MB this "
                "server accepts; crop or downsample the scene."
            },
            status_code=413,
        )

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers") or []).get(b"content-length", b"")
        if declared.isdigit() and int(declared) > self.limit:
            await self._refusal()(scope, receive, send)
            return
        received = 0
        cut_off = False
        started = False

        async def counted_receive() -> dict[str, Any]:
            nonlocal received, cut_off
            message: dict[str, Any] = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.limit:
                    cut_off = True
                    return {"type": "http.disconnect"}  # the app stops reading here
            return message

        async def guarded_send(message: dict[str, Any]) -> None:
            nonlocal started
            if cut_off:
                return  # the app's reply to the "disconnect" is replaced by the 413
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, counted_receive, guarded_send)
        except Exception:
            if not cut_off:
                raise
        if cut_off and not started:
            await self._refusal()(scope, receive, send)


def create_api(
    runtime: Runtime, *, lifespan: Callable[[FastAPI], AbstractAsyncContextManager[None]]
) -> FastAPI:
    """The app serving ``runtime``; ``lifespan`` starts and stops what runs beside it."""
    settings = runtime.settings
    app = FastAPI(
        title="Stealthnav",
        version=__version__,
        description=DESCRIPTION,
        openapi_tags=TAGS,
        lifespan=lifespan,
    )
    app.state.runtime = runtime
    install_error_handlers(app)
    app.add_middleware(BodySizeGuard, limit=settings.max_upload_bytes + UPLOAD_OVERHEAD_BYTES)
    # Outermost: the request id and the metrics cover every answer, a refused body's too.
    app.add_middleware(RequestLog, log_lines=settings.log_requests)

    api = APIRouter(prefix="/api")
    for module in (health, metrics, scenes, sessions, queries, costmaps, plan, missions, ioc):
        api.include_router(module.router)
    app.include_router(api)
    app.include_router(viewer.router)
    app.include_router(pages.router)
    app.mount(
        "/static",
        PageFiles(directory=settings.frontend_dir, check_dir=False),
        name="static",
    )
    return app
