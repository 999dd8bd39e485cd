"""Run the Alembic migrations from code (``stealthnav serve`` and ``stealthnav db upgrade``).

The revisions are the ones installed with the package (:func:`backend.resources.migrations_dir`),
so an installed wheel migrates from any directory; ``alembic.ini`` at the top of the source
tree is for the ``alembic`` command of developers (new revisions) and names the same options.
"""

from __future__ import annotations

from alembic import command
from alembic.config import Config
from alembic.migration import MigrationContext

from backend.resources import migrations_dir
from backend.store.database import make_engine


def alembic_config(url: str) -> Config:
    """The Alembic configuration of the installed migrations, aimed at the database ``url``.

    The URL travels in ``attributes`` rather than the ini option, so that ``%`` in a
    password or in connect options is not read as ini interpolation.
    """
    cfg = Config()
    cfg.set_main_option("script_location", str(migrations_dir()))
    cfg.set_main_option("path_separator", "os")
    cfg.set_main_option("file_template", "%%(rev)s_%%(slug)s")
    cfg.attributes["url"] = url
    cfg.attributes["configure_logging"] = False
    return cfg


def upgrade_database(url: str, revision: str = "head") -> None:
    """Migrate the database at ``url`` to ``revision`` (creating every table on an empty one)."""
    command.upgrade(alembic_config(url), revision)


def current_revision(url: str) -> str | None:
    """The revision the database at ``url`` is at, or None if it was never migrated."""
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            return MigrationContext.configure(conn).get_current_revision()
    finally:
        engine.dispose()
