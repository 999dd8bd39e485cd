"""A session's candidate trajectories as the services use them: read once, then kept in memory."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from sqlalchemy.orm import Session

from backend.services.errors import NotFoundError
from backend.services.runtime import runtime_of
from backend.services.sessions.state import missing
from backend.store.models import CandidateRow
from backend.store.repositories import SessionRepository


@dataclass(frozen=True)
class SessionCandidates:
    """A session's candidate trajectories (immutable, cached per session)."""

    ids: tuple[str, ...]
    points: tuple[list[list[float]], ...]
    """Per candidate, [[x, y], ...] metres."""
    features: NDArray[np.float64]
    """(K, G) feature vectors in the session's feature order."""

    @property
    def n_pairs(self) -> int:
        k = len(self.ids)
        return k * (k - 1) // 2

    @classmethod
    def of_rows(cls, rows: list[CandidateRow]) -> SessionCandidates:
        return cls(
            ids=tuple(r.id for r in rows),
            points=tuple(r.points for r in rows),
            features=np.array([r.features for r in rows], np.float64),
        )


def session_candidates(db: Session, session_id: str) -> SessionCandidates:
    """The candidates of a session (read once, then kept in memory).

    Raises :class:`NotFoundError` when it has none: every session is made with its
    candidates, so the session is unknown or was deleted (e.g. while a request read it).
    """

    def read() -> SessionCandidates:
        rows = SessionRepository(db).candidates(session_id)
        if not rows:
            raise NotFoundError(missing(session_id))
        return SessionCandidates.of_rows(rows)

    return runtime_of(db).candidates.get_or_make(session_id, read)


def keep_candidates(db: Session, session_id: str) -> None:
    """Read a new session's candidates into memory now: its first pair is asked for at once."""
    runtime_of(db).candidates.put(
        session_id, SessionCandidates.of_rows(SessionRepository(db).candidates(session_id))
    )
