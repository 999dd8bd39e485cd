"""The Alembic migrations, installed with the package as ``backend.migrations`` (see setup.py)."""
