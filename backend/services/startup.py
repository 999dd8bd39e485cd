"""Getting a data dir and database ready to serve: migrations, the data dir's scene files
stored in the database, the demo scene, the admin token."""

from __future__ import annotations

import logging

from backend.planning import execution, warm_up
from backend.services import scenes
from backend.services.runtime import Runtime
from backend.store import upgrade_database
from backend.store.files import ADMIN_TOKEN_FILE

log = logging.getLogger(__name__)


def prepare(runtime: Runtime) -> None:
    """Migrate the database, store the data dir's scene files in it, load the demo world if
    there is no scene, announce the admin token."""
    upgrade_database(runtime.settings.resolved_database_url)
    with runtime.session_factory() as db:
        scenes.adopt_data_dir_files(db)
        scenes.ensure_demo_scene(db)
    # Load the compiled planner and path-following kernels now, so that no request waits for them.
    warm_up()
    execution.warm_up()
    if runtime.admin_token_made:
        print(
            f"stealthnav: admin token (kept in {runtime.data.root / ADMIN_TOKEN_FILE}): "
            f"{runtime.admin_token}",
            flush=True,
        )
        runtime.admin_token_made = False
