"""The Alembic revisions build exactly the tables the models describe, on SQLite and PostgreSQL."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import Connection, inspect, text

from backend.learning import LearnerConfig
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


def test_sessions_stored_before_their_learner_keep_the_thesis_learner(tmp_path: Path) -> None:
    """Revision 0006 gives the sessions of an older database the thesis's learner (with each
    one's acquisition), and the costmaps an empty map of layer kinds (thesis weights)."""
    url = f"sqlite:///{tmp_path / 'old.db'}"
    upgrade_database(url, "0003")
    engine = make_engine(url)
    scene = {"id": "s" * 32, "name": "old", "created_at": "2026-01-01 00:00:00", "width": 4,
             "height": 4, "resolution": 1.0, "origin_x": 0.0, "origin_y": 0.0, "classes": "[]",
             "groups": "{}", "lethal": "[]", "fingerprint": "f", "array_file": "a.npz",
             "source": "demo", "source_detail": "{}"}  # fmt: skip
    try:
        with engine.begin() as conn:
            conn.execute(
                text(f"INSERT INTO scenes ({', '.join(scene)}) VALUES (:{', :'.join(scene)})"),
                scene,
            )
            for n, acquisition in enumerate(("mutual_information", "random", "random")):
                row = {"id": f"{n}" * 32, "scene_id": scene["id"], "annotator": "a",
                       "mode": "traversability", "start_x": 0.5, "start_y": 0.5, "goal_x": 3.5,
                       "goal_y": 3.5, "n_requested": 4, "acquisition": acquisition, "seed": 0,
                       "token_hash": "h", "features": "[]", "status": "open",
                       "created_at": "2026-01-01 00:00:00"}  # fmt: skip
                conn.execute(
                    text(f"INSERT INTO sessions ({', '.join(row)}) VALUES (:{', :'.join(row)})"),
                    row,
                )
    finally:
        engine.dispose()
    upgrade_database(url)
    assert _diffs(url) == []
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            rows = conn.execute(text("SELECT acquisition, learner FROM sessions ORDER BY id")).all()
    finally:
        engine.dispose()
    for acquisition, learner in rows:
        config = LearnerConfig.from_dict(json.loads(learner))
        assert config == dataclasses.replace(LearnerConfig.thesis(), acquisition=acquisition)
    assert [r[0] for r in rows] == ["mutual_information", "random", "random"]


def test_invitations_that_took_one_number_twice_get_numbers_of_their_own(tmp_path: Path) -> None:
    """Revision 0008 makes (study, number) unique: of two invitations of one number, the first
    made keeps it and the later one gets the number after the study's largest."""
    url = f"sqlite:///{tmp_path / 'old.db'}"
    upgrade_database(url, "0007")
    engine = make_engine(url)
    when = "2026-01-01 00:00:0{}"
    scene = {"id": "s" * 32, "name": "old", "created_at": when.format(0), "width": 4,
             "height": 4, "resolution": 1.0, "origin_x": 0.0, "origin_y": 0.0, "classes": "[]",
             "groups": "{}", "lethal": "[]", "fingerprint": "f", "array_file": "a.npz",
             "source": "demo", "source_detail": "{}"}  # fmt: skip
    study = {"id": "t" * 32, "name": "old", "scene_id": scene["id"], "mode": "traversability",
             "start_x": 0.5, "start_y": 0.5, "goal_x": 3.5, "goal_y": 3.5, "n_requested": 4,
             "target_answers": 6, "repeats": 0, "seed": 0, "features": "[]",
             "created_at": when.format(0)}  # fmt: skip
    condition = {"id": "c" * 32, "study_id": study["id"], "index": 0, "name": "default",
                 "learner": "{}"}  # fmt: skip

    def insert(conn: Connection, table: str, row: dict[str, object]) -> None:
        quoted = ", ".join(f'"{k}"' for k in row)
        conn.execute(text(f"INSERT INTO {table} ({quoted}) VALUES (:{', :'.join(row)})"), row)

    # Numbers as a race left them: 0, 1, 1 (the later made second), 2.
    made = [(0, "a", 1), (1, "b", 2), (1, "c", 4), (2, "d", 3)]
    try:
        with engine.begin() as conn:
            insert(conn, "scenes", scene)
            insert(conn, "studies", study)
            insert(conn, "study_conditions", condition)
            for number, name, second in made:
                session = {"id": name * 32, "scene_id": scene["id"], "annotator": name,
                           "mode": "traversability", "start_x": 0.5, "start_y": 0.5,
                           "goal_x": 3.5, "goal_y": 3.5, "n_requested": 4,
                           "acquisition": "random", "seed": 1 + number, "token_hash": name,
                           "features": "[]", "status": "open", "learner": "{}",
                           "created_at": when.format(second)}  # fmt: skip
                insert(conn, "sessions", session)
                insert(conn, "invitations", {"id": name.upper() * 32, "study_id": study["id"],
                       "annotator": name, "session_id": session["id"],
                       "condition_id": condition["id"], "number": number, "repeat_plan": "[]",
                       "created_at": when.format(second)})  # fmt: skip
    finally:
        engine.dispose()
    upgrade_database(url)
    assert _diffs(url) == []
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            numbers = dict(conn.execute(text("SELECT annotator, number FROM invitations")).all())
    finally:
        engine.dispose()
    assert numbers == {"a": 0, "b": 1, "d": 2, "c": 3}
