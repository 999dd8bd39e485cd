"""Persistence: SQLAlchemy models, engines, Alembic migrations and the data dir on disk."""

from backend.store.database import make_engine, make_session_factory
from backend.store.files import DataDir
from backend.store.migrate import upgrade_database

__all__ = ["DataDir", "make_engine", "make_session_factory", "upgrade_database"]
