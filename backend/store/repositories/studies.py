"""Studies: their shared candidates, conditions and invitations (each names one session)."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import delete, func, select

from backend.store.models import (
    AnswerRow,
    InvitationRow,
    LabelSession,
    QueryRow,
    StudyCandidateRow,
    StudyConditionRow,
    StudyRow,
)
from backend.store.repositories.base import TableRepository
from backend.store.repositories.sessions import SessionRepository


@dataclass(frozen=True)
class StudyAnswer:
    """One stored answer of a study session, with what places it in the study."""

    invitation: InvitationRow
    query: QueryRow
    answer: AnswerRow


class StudyRepository(TableRepository[StudyRow]):
    """The ``studies`` table and its children."""

    model = StudyRow

    # ------------------------------------------------------------------ reading
    def all(self) -> list[StudyRow]:
        """Every study, newest first."""
        return list(
            self.db.scalars(select(StudyRow).order_by(StudyRow.created_at.desc(), StudyRow.id))
        )

    def candidates(self, study_id: str) -> list[StudyCandidateRow]:
        """The study's shared candidates by index."""
        return list(
            self.db.scalars(
                select(StudyCandidateRow)
                .where(StudyCandidateRow.study_id == study_id)
                .order_by(StudyCandidateRow.index)
            )
        )

    def conditions(self, study_id: str) -> list[StudyConditionRow]:
        """The study's conditions in their order."""
        return list(
            self.db.scalars(
                select(StudyConditionRow)
                .where(StudyConditionRow.study_id == study_id)
                .order_by(StudyConditionRow.index)
            )
        )

    def invitations(self, study_id: str) -> list[InvitationRow]:
        """The study's invitations in the order they were made."""
        return list(
            self.db.scalars(
                select(InvitationRow)
                .where(InvitationRow.study_id == study_id)
                .order_by(InvitationRow.number)
                .execution_options(populate_existing=True)
            )
        )

    def invitation_of_session(self, session_id: str) -> InvitationRow | None:
        """The invitation that made a session (None: a session of its own, in no study)."""
        return self.db.scalar(select(InvitationRow).where(InvitationRow.session_id == session_id))

    def study_of_session(self, session_id: str) -> tuple[StudyRow, InvitationRow] | None:
        """The study a session belongs to, with its invitation (None: in no study)."""
        found = self.db.execute(
            select(StudyRow, InvitationRow)
            .join(InvitationRow, InvitationRow.study_id == StudyRow.id)
            .where(InvitationRow.session_id == session_id)
        ).first()
        return None if found is None else (found[0], found[1])

    def answer_counts(self, study_id: str) -> dict[str, int]:
        """Stored answers per session of the study (sessions without one are left out)."""
        return {
            sid: int(n)
            for sid, n in self.db.execute(
                select(AnswerRow.session_id, func.count())
                .join(InvitationRow, InvitationRow.session_id == AnswerRow.session_id)
                .where(InvitationRow.study_id == study_id)
                .group_by(AnswerRow.session_id)
            )
        }

    def answers(self, study_id: str) -> list[StudyAnswer]:
        """Every answer of the study's sessions, in the order they were given (read fresh)."""
        rows = self.db.execute(
            select(InvitationRow, QueryRow, AnswerRow)
            .join(AnswerRow, AnswerRow.session_id == InvitationRow.session_id)
            .join(QueryRow, QueryRow.id == AnswerRow.query_id)
            .where(InvitationRow.study_id == study_id)
            .order_by(AnswerRow.answered_at, InvitationRow.number, QueryRow.index)
            .execution_options(populate_existing=True)
        )
        return [StudyAnswer(invitation=i, query=q, answer=a) for i, q, a in rows]

    def count_for_scene(self, scene_id: str) -> int:
        return int(
            self.db.scalar(
                select(func.count()).select_from(StudyRow).where(StudyRow.scene_id == scene_id)
            )
            or 0
        )

    # ------------------------------------------------------------------ writing
    def add_children(self, *rows: object) -> None:
        """Add rows of a study: candidates, conditions, invitations (not flushed)."""
        self.db.add_all(rows)

    def flush(self) -> None:
        """Send what was added (the unique guard of (study, annotator) fires here)."""
        self.db.flush()

    def delete(self, study_id: str) -> None:
        """Delete a study with its candidates, conditions, invitations and their sessions."""
        sessions = SessionRepository(self.db)
        session_ids = list(
            self.db.scalars(
                select(InvitationRow.session_id).where(InvitationRow.study_id == study_id)
            )
        )
        self.db.execute(delete(InvitationRow).where(InvitationRow.study_id == study_id))
        for sid in session_ids:
            sessions.delete(sid)
        self.db.execute(delete(StudyConditionRow).where(StudyConditionRow.study_id == study_id))
        self.db.execute(delete(StudyCandidateRow).where(StudyCandidateRow.study_id == study_id))
        self.db.execute(delete(StudyRow).where(StudyRow.id == study_id))

    def session_ids(self, study_id: str) -> list[str]:
        return list(
            self.db.scalars(
                select(LabelSession.id)
                .join(InvitationRow, InvitationRow.session_id == LabelSession.id)
                .where(InvitationRow.study_id == study_id)
            )
        )
