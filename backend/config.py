"""The service's settings: where its data lives, which database, which tokens and limits.

Values come from the environment (``STEALTHNAV_*``, and ``DATABASE_URL`` for the
database) or from the command line of ``stealthnav serve``; :func:`get_settings`
builds them once per process. Tests build their own :class:`Settings` and pass
them to ``create_app``.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from backend.resources import pages_dir


class Settings(BaseSettings):
    """Everything the service can be configured with."""

    model_config = SettingsConfigDict(
        env_prefix="STEALTHNAV_", extra="ignore", populate_by_name=True
    )

    data_dir: Path = Path("data")
    """Runtime data: the SQLite file, scene arrays, caches of derived arrays, the admin token."""
    database_url: str | None = Field(
        default=None, validation_alias=AliasChoices("DATABASE_URL", "STEALTHNAV_DATABASE_URL")
    )
    """Any SQLAlchemy URL; unset means the SQLite file ``<data_dir>/stealthnav.db``."""
    admin_token: str | None = None
    """Bearer token of the admin endpoints; unset means one is made and kept in the data dir."""
    host: str = "127.0.0.1"
    port: int = 8000
    viewer_port: int = 8081
    """Port of the live 3D viewer (loopback only)."""
    demo_seed: int = 0
    """Seed of the demo world loaded as the first scene."""
    demo_size: int = 256
    """Cells a side of the demo world loaded as the first scene."""
    max_upload_bytes: int = 128 * 1024 * 1024
    """Largest scene file accepted by ``POST /api/scenes/upload``."""
    open_enrolment: bool = True
    """Anyone may start a labelling session of their own (``POST /api/sessions`` without the
    admin token). Off: only the admin may, and annotators label through study invitations."""
    uploads_admin_only: bool = False
    """Scene and trajectory uploads need the admin token (they always keep their size limit)."""
    frontend_dir: Path = Field(default_factory=pages_dir)
    """Static pages served at ``/label``, ``/admin``, ``/plan`` and ``/static`` (default: the
    pages installed with the package, :func:`backend.resources.pages_dir`)."""
    prepare_on_start: bool = True
    """Migrate the database and load the demo scene when the app starts."""
    log_requests: bool = True
    """Log one line per request (method, path, route, status, milliseconds, request id)."""
    log_format: Literal["json", "text"] = "json"
    """How ``stealthnav serve`` writes its log lines: one JSON object a line, or plain text."""
    belief_workers: int = 2
    """Worker processes for belief updates (0: in the request's thread); see services.beliefs."""
    belief_worker_nice: int = Field(default=10, ge=0, le=19)
    """How much lower the belief workers' CPU priority is than the server's (Unix nice, 0-19):
    a request being served, and the database on the same host, go before the workers'
    sampler runs, most of which are speculation; see services.beliefs."""
    study_fit_workers: int = 1
    """Worker processes for studies' background pooled fits, and one more for a fit a request
    waits for (0: threads of this process); see services.fits."""
    live_viewer: bool = False
    """Start the live 3D viewer (loopback, ``viewer_port``) with the app; ``serve`` turns it on."""
    redis_url: str | None = Field(
        default=None, validation_alias=AliasChoices("REDIS_URL", "STEALTHNAV_REDIS_URL")
    )
    """A Redis every server process reaches (``redis://host:6379/0``): belief chain states are
    shared there, so that a session's next answer on another process needs no replay."""
    redis_prefix: str = "stealthnav:"
    """Prefix of every Redis key (several deployments on one Redis keep apart)."""
    belief_sharing: Literal["auto", "redis", "database", "off"] = "auto"
    """Where belief chain states are shared between processes; ``auto``: Redis when
    ``redis_url`` is set, else the database when it is not a SQLite file, else nowhere."""

    @property
    def resolved_database_url(self) -> str:
        """The database URL in use: ``database_url`` or the SQLite file in the data dir."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'stealthnav.db').resolve()}"

    @property
    def resolved_belief_sharing(self) -> Literal["redis", "database", "off"]:
        """Where belief chain states are shared (``belief_sharing`` with ``auto`` resolved)."""
        if self.belief_sharing != "auto":
            return self.belief_sharing
        if self.redis_url:
            return "redis"
        if not self.resolved_database_url.startswith("sqlite"):
            return "database"
        return "off"


@lru_cache
def get_settings() -> Settings:
    """The process's settings, read from the environment once."""
    return Settings()
