"""Stored files and shared belief chain states: named bytes in the database."""

from __future__ import annotations

from datetime import timedelta
from typing import Any

from sqlalchemy import delete, select
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.orm import Session

from backend.store.models import BeliefChainRow, StoredFile, utcnow


class StoredFileRepository:
    """The ``stored_files`` table: a file's bytes by name."""

    def __init__(self, db: Session) -> None:
        self.db = db

    def get(self, name: str) -> StoredFile | None:
        """The stored file ``name`` with its bytes, or None."""
        return self.db.get(StoredFile, name)

    def exists(self, name: str) -> bool:
        return self.db.scalar(select(StoredFile.name).where(StoredFile.name == name)) is not None

    def names(self, prefix: str = "") -> list[str]:
        """The names stored, sorted; only those starting with ``prefix`` when given."""
        query = select(StoredFile.name).order_by(StoredFile.name)
        if prefix:
            query = query.where(StoredFile.name.startswith(prefix, autoescape=True))
        return list(self.db.scalars(query))

    def put(self, name: str, data: bytes, sha256: str) -> None:
        """Store ``data`` under ``name``, replacing what was there (not committed)."""
        self.delete(name)
        self.db.add(StoredFile(name=name, data=data, size=len(data), sha256=sha256))

    def delete(self, name: str) -> None:
        self.db.execute(delete(StoredFile).where(StoredFile.name == name))


class BeliefChainRepository:
    """The ``belief_chains`` table: sessions' belief chain states by (session, answers) key."""

    def __init__(self, db: Session) -> None:
        self.db = db

    def get(self, key: str) -> bytes | None:
        data: bytes | None = self.db.scalar(
            select(BeliefChainRow.data).where(BeliefChainRow.key == key)
        )
        return data

    def _insert(self, key: str, session_id: str, n_answers: int, data: bytes) -> Any:
        """An INSERT of one row in this database's dialect (its ON CONFLICT clauses)."""
        insert = sqlite_insert if self.db.get_bind().dialect.name == "sqlite" else pg_insert
        return insert(BeliefChainRow).values(
            key=key, session_id=session_id, n_answers=n_answers, data=data, created_at=utcnow()
        )

    def put(
        self, key: str, session_id: str, n_answers: int, data: bytes, *, keep: int | None
    ) -> None:
        """Store a state, replacing one under ``key``, and forget the session's states more than
        ``keep`` answers older (None: forget none) (not committed).

        One statement stores it (an upsert): two processes writing one key at once both
        succeed, the later write replacing the earlier, where a delete and an insert would
        have failed one of them on the key."""
        if keep is not None:
            self.db.execute(
                delete(BeliefChainRow).where(
                    BeliefChainRow.session_id == session_id,
                    BeliefChainRow.n_answers < n_answers - keep,
                )
            )
        insert = self._insert(key, session_id, n_answers, data)
        self.db.execute(
            insert.on_conflict_do_update(
                index_elements=[BeliefChainRow.key],
                set_={
                    "n_answers": insert.excluded.n_answers,
                    "data": insert.excluded.data,
                    "created_at": insert.excluded.created_at,
                },
            )
        )

    def claim(self, key: str, session_id: str, n_answers: int, *, hold_s: float) -> bool:
        """Store an empty row under ``key`` unless there is one younger than ``hold_s``
        seconds; whether this call stored it (one statement: of two processes claiming at
        once, exactly one gets it) (not committed)."""
        now = utcnow()
        insert = self._insert(key, session_id, n_answers, b"")
        # RETURNING says whether the row was written (a row count is not given by every driver).
        stored = self.db.scalar(
            insert.on_conflict_do_update(
                index_elements=[BeliefChainRow.key],
                set_={"created_at": insert.excluded.created_at},
                where=BeliefChainRow.created_at < now - timedelta(seconds=hold_s),
            ).returning(BeliefChainRow.key)
        )
        return stored is not None

    def delete(self, key: str) -> None:
        """Forget the row under ``key``, if any (not committed)."""
        self.db.execute(delete(BeliefChainRow).where(BeliefChainRow.key == key))

    def claimed(self, key: str, *, hold_s: float) -> bool:
        """Whether a row under ``key`` was stored (claimed) in the last ``hold_s`` seconds."""
        since = utcnow() - timedelta(seconds=hold_s)
        found = self.db.scalar(
            select(BeliefChainRow.key).where(
                BeliefChainRow.key == key, BeliefChainRow.created_at >= since
            )
        )
        return found is not None
