"""The Alembic revisions build exactly the tables the models describe, on SQLite and PostgreSQL."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import inspect

from backend.store import make_engine, upgrade_database
from backend.store.migrate import current_revision
from backend.store.models import Base


def _diffs(url: str) -> list[object]:
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            ctx = MigrationContext.configure(conn, opts={"compare_type": True})
            return list(compare_metadata(ctx, Base.metadata))
    finally:
        engine.dispose()


def test_upgrade_head_on_an_empty_sqlite_file_equals_the_models(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'empty.db'}"
    assert current_revision(url) is None
    upgrade_database(url)
    assert current_revision(url) is not None
    assert _diffs(url) == []
    upgrade_database(url)  # a second upgrade is a no-op
    assert _diffs(url) == []


def test_the_sqlite_file_is_in_wal_mode_with_foreign_keys(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'wal.db'}")
    try:
        with engine.connect() as conn:
            assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
            assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
    finally:
        engine.dispose()


@pytest.mark.postgres
def test_upgrade_head_on_an_empty_postgres_schema_equals_the_models(
    postgres_schema_factory: Callable[[], str],
) -> None:
    url = postgres_schema_factory()
    assert current_revision(url) is None
    upgrade_database(url)
    assert _diffs(url) == []
    engine = make_engine(url)
    try:
        tables = set(inspect(engine).get_table_names())
    finally:
        engine.dispose()
    assert set(Base.metadata.tables) <= tables


def test_the_db_upgrade_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from backend.cli import main

    monkeypatch.delenv("DATABASE_URL", raising=False)
    assert main(["db", "upgrade", "--data-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    from alembic.script import ScriptDirectory

    from backend.store.migrate import alembic_config

    head = ScriptDirectory.from_config(alembic_config("sqlite://")).get_current_head()
    assert "stealthnav.db" in out and f"revision {head}" in out
    assert _diffs(f"sqlite:///{tmp_path / 'stealthnav.db'}") == []
