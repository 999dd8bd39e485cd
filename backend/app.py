"""Serving Stealthnav: what ``stealthnav serve`` and ``stealthnav db`` do.

``serve`` builds the settings from the command line over the environment,
makes the app (which migrates the database and loads the demo world on
start-up), starts the live 3D viewer when it is installed, and runs uvicorn
with one log line per request (ours, not uvicorn's access log).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from backend.config import Settings

log = logging.getLogger("stealthnav")


def settings_with(**overrides: Any) -> Settings:
    """The environment's settings with the given (non-None) values put over them."""
    return Settings(**{k: v for k, v in overrides.items() if v is not None})


def configure_logging() -> None:
    logging.basicConfig(
        level=logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )


def serve(
    *,
    host: str | None = None,
    port: int | None = None,
    data_dir: str | Path | None = None,
    viewer_port: int | None = None,
) -> None:
    """Migrate, load the demo scene if there is none, and serve until interrupted."""
    import uvicorn

    from backend.api.main import create_app

    configure_logging()
    settings = settings_with(
        host=host,
        port=port,
        data_dir=None if data_dir is None else Path(data_dir),
        viewer_port=viewer_port,
        live_viewer=True,
    )
    app = create_app(settings)
    log.info(
        "serving http://%s:%d (data in %s, database %s)",
        settings.host,
        settings.port,
        settings.data_dir.resolve(),
        _redacted(settings.resolved_database_url),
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
    """Migrate the configured database to the newest revision; return a line saying so."""
    from backend.store.migrate import current_revision, upgrade_database

    settings = settings_with(data_dir=None if data_dir is None else Path(data_dir))
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    url = settings.resolved_database_url
    upgrade_database(url)
    return f"{_redacted(url)} is at revision {current_revision(url)}"


def _redacted(url: str) -> str:
    from sqlalchemy.engine import make_url

    return make_url(url).render_as_string(hide_password=True)
