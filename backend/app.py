"""Serving Stealthnav: the app composed from its parts, and what ``stealthnav serve`` / ``db`` do.

:func:`create_app` is the composition root: it builds the runtime (database,
files, caches, belief workers), the API on it, and the lifespan that prepares
the database, starts the belief workers and, when asked, the live 3D viewer
(``viewer.live``), which it gives to the services as a
:class:`backend.services.live.LiveView` together with a way to read a session's
pair. ``serve`` builds the settings from the command line over the environment
and runs uvicorn with one log line per request (ours, not uvicorn's access log).
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import uvicorn
from fastapi import FastAPI
from fastapi.concurrency import run_in_threadpool
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session

import backend
from backend import __version__
from backend.api.logs import JsonLogFormatter, TextLogFormatter
from backend.api.main import create_api
from backend.config import Settings, get_settings
from backend.services import scenes, sessions
from backend.services.runtime import Runtime, build_runtime
from backend.services.startup import prepare
from backend.store import DataDir, make_engine, make_session_factory
from backend.store.blobs import CachedFileStore, DatabaseFileStore
from backend.store.migrate import current_revision, upgrade_database
from viewer.live import LiveViewer, PairForSession, start_live_viewer
from viewer.scene import QueryScene

log = logging.getLogger("stealthnav")


def create_app(settings: Settings | None = None) -> FastAPI:
    """The Stealthnav app on ``settings`` (default: :func:`backend.config.get_settings`)."""
    settings = settings or get_settings()
    runtime = build_runtime(settings)

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        if settings.prepare_on_start:
            await run_in_threadpool(prepare, runtime)
        await run_in_threadpool(runtime.beliefs.start)
        viewer = start_viewer(runtime) if settings.live_viewer else None
        try:
            yield
        finally:
            runtime.live_viewer = None
            runtime.viewer_pushes.shutdown()  # a push in flight ends before its viewer stops
            if viewer is not None:
                viewer.stop()
            runtime.dispose()

    return create_api(runtime, lifespan=lifespan)


def live_pairs(session_factory: Callable[[], Session]) -> PairForSession:
    """Session id -> the scene of its latest pair, read in a database session of its own.

    The live viewer calls it from one of viser's threads; it only reads, so an admin
    watching never marks a pair as shown (the annotator's response times stay true).
    """

    def pair_for_session(session_id: str) -> QueryScene:
        with session_factory() as db:
            return QueryScene.of_pair(sessions.latest_query_pair(db, session_id))

    return pair_for_session


def start_viewer(runtime: Runtime) -> LiveViewer:
    """Start the live 3D viewer on loopback and hand it to the services."""
    viewer = start_live_viewer(
        runtime.settings.viewer_port,
        host="127.0.0.1",
        pair_for_session=live_pairs(runtime.session_factory),
    )
    runtime.live_viewer = viewer  # missions planned from now on are pushed to it
    # The port it really listens on (viser moves on when the asked one is taken; 0 = any).
    log.info("live 3D viewer on %s", viewer.url)
    return viewer


def settings_with(**overrides: Any) -> Settings:
    """The environment's settings with the given (non-None) values put over them."""
    return Settings(**{k: v for k, v in overrides.items() if v is not None})


def configure_logging(log_format: str = "json") -> None:
    """Log lines (ours and uvicorn's) at INFO to stderr, each with its request's id."""
    handler = logging.StreamHandler()
    handler.setFormatter(JsonLogFormatter() if log_format == "json" else TextLogFormatter())
    logging.basicConfig(level=logging.INFO, handlers=[handler], force=True)


def serve(
    *,
    host: str | None = None,
    port: int | None = None,
    data_dir: str | Path | None = None,
    viewer_port: int | None = None,
) -> None:
    """Migrate, load the demo scene if there is none, and serve until interrupted."""
    settings = settings_with(
        host=host,
        port=port,
        data_dir=None if data_dir is None else Path(data_dir),
        viewer_port=viewer_port,
        live_viewer=True,
    )
    configure_logging(settings.log_format)
    app = create_app(settings)
    log.info(
        "serving http://%s:%d (data in %s, database %s; stealthnav %s from %s)",
        settings.host,
        settings.port,
        settings.data_dir.resolve(),
        _redacted(settings.resolved_database_url),
        __version__,
        Path(backend.__file__).parent,
    )
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        access_log=False,
        log_config=None,
        timeout_graceful_shutdown=5,
    )


def upgrade(*, data_dir: str | Path | None = None) -> str:
    """Migrate the configured database to the newest revision and store in it the scene files
    only the data dir holds; return a line saying so."""
    settings = settings_with(data_dir=None if data_dir is None else Path(data_dir))
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    url = settings.resolved_database_url
    upgrade_database(url)
    engine = make_engine(url)
    try:
        files = CachedFileStore(
            DatabaseFileStore(make_session_factory(engine)), DataDir(settings.data_dir)
        )
        with make_session_factory(engine)() as db:
            adopted = scenes.adopt_data_dir_files(db, files)
    finally:
        engine.dispose()
    stored = f"; {len(adopted)} scene files of the data dir now stored in it" if adopted else ""
    return f"{_redacted(url)} is at revision {current_revision(url)}{stored}"


def _redacted(url: str) -> str:
    return make_url(url).render_as_string(hide_password=True)
