"""Getting a data dir and database ready to serve: migrations, the demo scene, the admin token."""

from __future__ import annotations

import importlib
import importlib.util
import logging
import os
import secrets
from pathlib import Path
from typing import Any

from backend.config import Settings
from backend.services import scenes
from backend.services.runtime import Runtime
from backend.store import upgrade_database

log = logging.getLogger(__name__)

ADMIN_TOKEN_FILE = "admin_token"


def resolve_admin_token(settings: Settings, data_root: Path) -> tuple[str, bool]:
    """The admin token and whether it was made just now.

    ``STEALTHNAV_ADMIN_TOKEN`` wins; otherwise the token kept in the data dir, made
    (and kept, readable by its owner only) on the first start, so restarts keep it.
    """
    if settings.admin_token:
        return settings.admin_token, False
    path = data_root / ADMIN_TOKEN_FILE
    token = secrets.token_urlsafe(24)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        kept = path.read_text().strip()
        if kept:
            return kept, False
        path.write_text(token)  # an empty file left by a crash at first start
        return token, True
    with os.fdopen(fd, "w") as f:
        f.write(token)
    return token, True


def prepare(runtime: Runtime) -> None:
    """Migrate the database, load the demo world if there is no scene, announce the admin token."""
    upgrade_database(runtime.settings.resolved_database_url)
    with runtime.session_factory() as db:
        scenes.ensure_demo_scene(db)
    from backend.planning.planner import warm_up

    warm_up()  # load the compiled planner now, so that no request waits for it
    if runtime.admin_token_made:
        print(
            f"stealthnav: admin token (kept in {runtime.data.root / ADMIN_TOKEN_FILE}): "
            f"{runtime.admin_token}",
            flush=True,
        )
        runtime.admin_token_made = False


LIVE_VIEWER_MODULE = "viewer.live"


def start_live_viewer(runtime: Runtime) -> Any:
    """Start the live 3D viewer on loopback when the viewer provides one; its handle or None.

    The viewer package offers ``viewer.live.start_live_viewer(host=..., port=...,
    session_factory=..., data_dir=...)``; what it returns may have a ``stop()``,
    called when the app shuts down.
    """
    if importlib.util.find_spec("viewer") is None or (
        importlib.util.find_spec(LIVE_VIEWER_MODULE) is None
    ):
        log.info("no live 3D viewer installed (%s); serving without it", LIVE_VIEWER_MODULE)
        return None
    module = importlib.import_module(LIVE_VIEWER_MODULE)
    start = getattr(module, "start_live_viewer", None)
    if start is None:
        log.warning(
            "%s has no start_live_viewer(); serving without the live viewer", LIVE_VIEWER_MODULE
        )
        return None
    handle = start(
        host="127.0.0.1",
        port=runtime.settings.viewer_port,
        session_factory=runtime.session_factory,
        data_dir=runtime.data.root,
    )
    runtime.live_viewer = handle  # missions planned from now on are pushed to it
    # The port it really listens on (viser moves on when the asked one is taken; 0 = any).
    url = getattr(handle, "url", None) or (
        f"http://127.0.0.1:{getattr(handle, 'port', runtime.settings.viewer_port)}"
    )
    log.info("live 3D viewer on %s", url)
    return handle
