"""What the package carries besides its code: the pages and the database migrations.

In the source tree they stay in ``frontend/`` and ``migrations/``; setup.py maps
them into the package as ``backend.pages`` and ``backend.migrations``. So the
wheel holds them, and an editable install (``pip install -e .``, what ``make``
does) finds them in place: both through the same ``importlib.resources``
lookup, never through a path of the source tree.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

PAGES = "backend.pages"
"""The static pages (``frontend/`` in the source tree)."""
MIGRATIONS = "backend.migrations"
"""The Alembic environment and revisions (``migrations/`` in the source tree)."""


def resource_dir(package: str) -> Path:
    """The directory on disk of the resource package ``package``.

    Raises ``RuntimeError`` saying what to do when the installed package does not
    carry it (an editable install made before the package held its pages and
    migrations, for one).
    """
    try:
        root = resources.files(package)
    except ModuleNotFoundError:
        root = None
    path = Path(str(root)) if root is not None else None
    if path is None or not path.is_dir():
        raise RuntimeError(
            f"The installed stealthnav package has no '{package}'; reinstall it "
            "('pip install -e .' in a checkout, or 'pip install' the wheel)."
        )
    return path


def pages_dir() -> Path:
    """The pages' directory: ``label.html``, ``admin.html``, ``plan.html``, ``css/``, ``js/``."""
    return resource_dir(PAGES)


def migrations_dir() -> Path:
    """The Alembic script directory: ``env.py``, ``script.py.mako``, ``versions/``."""
    return resource_dir(MIGRATIONS)
