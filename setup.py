"""The package's layout where pyproject.toml cannot say it: the pages and the migrations inside.

``frontend/`` and ``migrations/`` stay where they are in the source tree; they are
mapped into the package as ``backend.pages`` and ``backend.migrations``, so that the
wheel carries them and an editable install finds them in place, both through
``importlib.resources`` (``backend.resources``). Everything else is in pyproject.toml.
"""

from setuptools import find_packages, setup

RESOURCES = {
    "backend.pages": "frontend",
    "backend.migrations": "migrations",
}
"""Package name -> directory of the source tree it is made from."""

setup(
    packages=[
        *find_packages(include=["backend", "backend.*", "viewer", "viewer.*"]),
        *RESOURCES,
        "backend.migrations.versions",
    ],
    package_dir=RESOURCES,
)
