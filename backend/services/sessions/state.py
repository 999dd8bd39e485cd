"""A labelling session as read from the database at one moment, and where its next pair goes."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from sqlalchemy.orm import Session

from backend.services.beliefs import Answer
from backend.services.errors import found
from backend.store.models import AnswerRow, LabelSession, QueryRow
from backend.store.repositories import SessionRepository


def missing(session_id: str) -> str:
    """The sentence of an unknown session id."""
    return f"There is no labelling session '{session_id}'."


def get_session(db: Session, session_id: str) -> LabelSession:
    """The session row ``session_id``, or :class:`NotFoundError`."""
    return found(SessionRepository(db).get(session_id), missing(session_id))


@dataclass(frozen=True)
class StudyPlan:
    """What a study asks of one of its sessions: how many answers, and which pairs again."""

    limit: int
    """The study's target answers: no query is asked past it (the session is then complete)."""
    repeats: Mapping[int, int] = field(default_factory=dict)
    """By position: the earlier query whose pair is asked again there, sides mirrored."""

    @classmethod
    def of_stored(cls, found: tuple[int, list[list[int]]] | None) -> StudyPlan | None:
        """The plan of (target answers, repeat plan) as stored; None for a session of its own."""
        if found is None:
            return None
        limit, repeats = found
        return cls(limit=limit, repeats={int(p): int(s) for p, s in repeats})


@dataclass
class SessionState:
    """A session's row, queries and answers, read fresh together."""

    row: LabelSession
    queries: list[QueryRow]
    """Ordered by index."""
    answers: dict[str, AnswerRow]
    """By query id."""
    plan: StudyPlan | None = None
    """The study's plan for this session (None: a session of its own)."""

    @classmethod
    def load(cls, db: Session, session_id: str, *, lock: bool = False) -> SessionState:
        """Read the session ``session_id`` fresh (two statements); :class:`NotFoundError` when
        there is none. With ``lock``, the session's row lock is taken first (the answers then
        read cannot change before this transaction ends)."""
        repo = SessionRepository(db)
        row, plan = found(repo.get_with_plan(session_id, lock=lock), missing(session_id))
        pairs = repo.queries_and_answers(session_id)
        return cls(
            row=row,
            queries=[q for q, _ in pairs],
            answers={a.query_id: a for _, a in pairs if a is not None},
            plan=StudyPlan.of_stored(plan),
        )

    @property
    def open_query(self) -> QueryRow | None:
        """The query waiting for an answer: the last one, if unanswered."""
        if self.queries and self.queries[-1].id not in self.answers:
            return self.queries[-1]
        return None

    @property
    def answered(self) -> list[tuple[QueryRow, AnswerRow]]:
        return [(q, self.answers[q.id]) for q in self.queries if q.id in self.answers]

    def answer_tuples(self) -> list[Answer]:
        """The answers as the belief takes them: (A's index, B's index, choice)."""
        return [(q.a_index, q.b_index, a.choice) for q, a in self.answered]

    def answer_times(self) -> list[float | None]:
        """Seconds each answer took (from showing its pair), oldest first; None where unknown."""
        return [None if a.response_ms is None else a.response_ms / 1000.0 for _, a in self.answered]

    def asked(self, before: int | None = None) -> set[frozenset[int]]:
        """The pairs asked (by the queries before index ``before``, when given)."""
        return {
            frozenset((q.a_index, q.b_index))
            for q in self.queries
            if before is None or q.index < before
        }


def shown_sides(
    row: LabelSession, pair: tuple[int, int] | None, index: int
) -> tuple[int, int, bool] | None:
    """(A's index, B's index, swapped) of the query at ``index``, or None when all were asked.

    The acquisition picks the pair; which one is shown on the left is a coin
    flip seeded by (session, index), so a replay of the session shows the same.
    """
    if pair is None:
        return None
    i, j = pair
    coin = np.random.default_rng([row.seed, index, int(row.id[:8], 16), 2])
    swapped = bool(coin.integers(2))
    return (int(j), int(i), True) if swapped else (int(i), int(j), False)


def next_query(
    row: LabelSession,
    pair: tuple[int, int] | None,
    index: int,
    plan: StudyPlan | None = None,
    earlier: Sequence[QueryRow] = (),
) -> QueryRow | None:
    """The query row at ``index`` for the acquisition's ``pair`` (None when all were asked).

    A study's session (``plan``) asks nothing past its target, and at a repeat
    position asks the pair of an ``earlier`` query again with its sides mirrored
    (whatever the acquisition picked).
    """
    if plan is not None:
        if index >= plan.limit:
            return None
        source = plan.repeats.get(index)
        if source is not None and source < len(earlier):
            before = earlier[source]
            return QueryRow(
                session_id=row.id,
                index=index,
                a_index=before.b_index,
                b_index=before.a_index,
                swapped=not before.swapped,
            )
    sides = shown_sides(row, pair, index)
    if sides is None:
        return None
    return QueryRow(
        session_id=row.id, index=index, a_index=sides[0], b_index=sides[1], swapped=sides[2]
    )
