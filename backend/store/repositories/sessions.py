"""Labelling sessions and what belongs to them: candidates, queries, answers, weight snapshots.

A session's rows are read fresh (``populate_existing``) wherever another writer
may have changed them, so that a retry after a lost race sees what won.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import delete, func, select, update

from backend.store.models import (
    AnswerRow,
    BeliefChainRow,
    CandidateRow,
    InvitationRow,
    LabelSession,
    QueryRow,
    StudyRow,
    WeightSnapshot,
)
from backend.store.repositories.base import TableRepository

_SESSION_TABLES = (BeliefChainRow, WeightSnapshot, AnswerRow, QueryRow, CandidateRow)
"""Every table holding a session's rows, in an order that deletes them safely."""


@dataclass(frozen=True)
class SessionActivity:
    """A session row with what the dashboard shows of it, all read from stored rows."""

    row: LabelSession
    n_answers: int
    n_candidates: int
    last_answer_at: datetime | None
    """When the latest answer was given (None before the first)."""
    convergence: float | None
    """Of the weights snapshot stored with the latest answer (None before the first)."""
    response_ms: tuple[float, ...]
    """The response time of every answer that has one."""


class SessionRepository(TableRepository[LabelSession]):
    """The ``sessions`` table and its children."""

    model = LabelSession

    # ------------------------------------------------------------------ reading
    def get_with_plan(
        self, session_id: str, *, lock: bool = False
    ) -> tuple[LabelSession, tuple[int, list[list[int]]] | None] | None:
        """The session row, read fresh, with (target answers, repeat plan) of its study (None
        for a session of its own), in one statement; None when there is no such session.
        With ``lock``, the session's row lock is taken for this transaction (PostgreSQL;
        SQLite has one writer), as :meth:`lock` takes it."""
        query = (
            select(LabelSession, StudyRow.target_answers, InvitationRow.repeat_plan)
            .outerjoin(InvitationRow, InvitationRow.session_id == LabelSession.id)
            .outerjoin(StudyRow, StudyRow.id == InvitationRow.study_id)
            .where(LabelSession.id == session_id)
            .execution_options(populate_existing=True)
        )
        if lock:
            # FOR NO KEY UPDATE: a second writer of the session waits, while rows that refer to
            # it (a belief chain state a worker stores meanwhile) may still be added.
            query = query.with_for_update(of=LabelSession, key_share=True)
        found = self.db.execute(query).first()
        if found is None:
            return None
        row, target, repeats = found
        plan = None if target is None else (int(target), [list(p) for p in repeats or []])
        return row, plan

    def queries_and_answers(self, session_id: str) -> list[tuple[QueryRow, AnswerRow | None]]:
        """The session's queries by index, each with its answer (None: unanswered), read fresh
        in one statement."""
        return [
            (q, a)
            for q, a in self.db.execute(
                select(QueryRow, AnswerRow)
                .outerjoin(AnswerRow, AnswerRow.query_id == QueryRow.id)
                .where(QueryRow.session_id == session_id)
                .order_by(QueryRow.index)
                .execution_options(populate_existing=True)
            )
        ]

    def queries(self, session_id: str) -> list[QueryRow]:
        """The session's queries by index, read fresh."""
        return list(
            self.db.scalars(
                select(QueryRow)
                .where(QueryRow.session_id == session_id)
                .order_by(QueryRow.index)
                .execution_options(populate_existing=True)
            )
        )

    def answers(self, session_id: str) -> list[AnswerRow]:
        """The session's answers, read fresh."""
        return list(
            self.db.scalars(
                select(AnswerRow)
                .where(AnswerRow.session_id == session_id)
                .execution_options(populate_existing=True)
            )
        )

    def candidates(self, session_id: str) -> list[CandidateRow]:
        """The session's candidate trajectories by index."""
        return list(
            self.db.scalars(
                select(CandidateRow)
                .where(CandidateRow.session_id == session_id)
                .order_by(CandidateRow.index)
            )
        )

    def query(self, query_id: str, *, fresh: bool = False) -> QueryRow | None:
        return self.db.get(QueryRow, query_id, populate_existing=fresh)

    def answer_to(self, query_id: str) -> AnswerRow | None:
        """The answer given to a query, if any."""
        return self.db.scalar(select(AnswerRow).where(AnswerRow.query_id == query_id))

    def snapshot_of(self, answer_id: str) -> WeightSnapshot | None:
        """The weights stored with an answer."""
        return self.db.scalar(select(WeightSnapshot).where(WeightSnapshot.answer_id == answer_id))

    def snapshots(self, session_id: str) -> dict[str, WeightSnapshot]:
        """Every weights snapshot of a session, by answer id."""
        return {
            s.answer_id: s
            for s in self.db.scalars(
                select(WeightSnapshot).where(WeightSnapshot.session_id == session_id)
            )
        }

    def count_answers(self, session_id: str) -> int:
        return int(
            self.db.scalar(
                select(func.count())
                .select_from(AnswerRow)
                .where(AnswerRow.session_id == session_id)
            )
            or 0
        )

    def activity(self) -> list[SessionActivity]:
        """Every session, newest first, with its dashboard figures (no belief is rebuilt)."""
        db = self.db
        n_answers = dict(
            db.execute(
                select(AnswerRow.session_id, func.count()).group_by(AnswerRow.session_id)
            ).all()
        )
        n_cands = dict(
            db.execute(
                select(CandidateRow.session_id, func.count()).group_by(CandidateRow.session_id)
            ).all()
        )
        last_answer = dict(
            db.execute(
                select(AnswerRow.session_id, func.max(AnswerRow.answered_at)).group_by(
                    AnswerRow.session_id
                )
            ).all()
        )
        # Undo deletes an answer's snapshot with it, so the largest n_answers is the latest.
        latest = (
            select(
                WeightSnapshot.session_id.label("session_id"),
                func.max(WeightSnapshot.n_answers).label("n_answers"),
            )
            .group_by(WeightSnapshot.session_id)
            .subquery()
        )
        convergence = dict(
            db.execute(
                select(WeightSnapshot.session_id, WeightSnapshot.convergence).join(
                    latest,
                    (WeightSnapshot.session_id == latest.c.session_id)
                    & (WeightSnapshot.n_answers == latest.c.n_answers),
                )
            ).all()
        )
        # A portable SQL median needs window functions per dialect; one float column is cheap.
        times: dict[str, list[float]] = {}
        for sid, ms in db.execute(
            select(AnswerRow.session_id, AnswerRow.response_ms).where(
                AnswerRow.response_ms.is_not(None)
            )
        ):
            if ms is not None:  # the query leaves these out; the check tells the type checker
                times.setdefault(sid, []).append(float(ms))
        rows = db.scalars(
            select(LabelSession).order_by(LabelSession.created_at.desc(), LabelSession.id.desc())
        )
        return [
            SessionActivity(
                row=row,
                n_answers=int(n_answers.get(row.id, 0)),
                n_candidates=int(n_cands.get(row.id, 0)),
                last_answer_at=last_answer.get(row.id),
                convergence=None if row.id not in convergence else float(convergence[row.id]),
                response_ms=tuple(times.get(row.id, ())),
            )
            for row in rows
        ]

    # ------------------------------------------------------------------ writing
    def lock(self, session_id: str) -> None:
        """Take the session's row lock for this transaction (PostgreSQL; SQLite has one writer)."""
        self.db.execute(
            select(LabelSession.id).where(LabelSession.id == session_id).with_for_update()
        )

    def add_children(self, *rows: object) -> None:
        """Add rows of a session: candidates, queries, answers, snapshots (not flushed)."""
        self.db.add_all(rows)

    def flush(self) -> None:
        """Send what was added (the unique guards of answers and queries fire here)."""
        self.db.flush()

    def mark_shown(self, query_id: str, when: datetime) -> bool:
        """Record when a query was first shown; a later showing changes nothing. Whether this
        call recorded it."""
        done = self.db.execute(
            update(QueryRow)
            .where(QueryRow.id == query_id, QueryRow.shown_at.is_(None))
            .values(shown_at=when)
        )
        return bool(getattr(done, "rowcount", 0) == 1)

    def take_back(self, session_id: str, query: QueryRow, answer: AnswerRow) -> None:
        """Remove ``answer`` (the last) with its snapshot and every later query; ``query``, the
        one it answered, is current (and not yet shown) again, and the session open."""
        db = self.db
        db.execute(
            delete(QueryRow).where(QueryRow.session_id == session_id, QueryRow.index > query.index)
        )
        db.execute(delete(WeightSnapshot).where(WeightSnapshot.answer_id == answer.id))
        db.execute(delete(AnswerRow).where(AnswerRow.id == answer.id))
        db.execute(update(QueryRow).where(QueryRow.id == query.id).values(shown_at=None))
        db.execute(update(LabelSession).where(LabelSession.id == session_id).values(status="open"))

    def delete(self, session_id: str) -> None:
        """Delete a session with its candidates, queries, answers and snapshots."""
        for table in _SESSION_TABLES:
            self.db.execute(delete(table).where(table.session_id == session_id))
        self.db.execute(delete(LabelSession).where(LabelSession.id == session_id))
