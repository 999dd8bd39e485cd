"""The dashboard's use cases: a session's summary, every session at a glance, export, delete."""

from __future__ import annotations

import numpy as np
from sqlalchemy.orm import Session

from backend.services.runtime import runtime_of
from backend.services.sessions import belief
from backend.services.sessions.candidates import session_candidates
from backend.services.sessions.labelling import weights_after
from backend.services.sessions.state import SessionState, get_session
from backend.services.sessions.views import (
    ExportAnswerView,
    ExportCandidateView,
    ExportQueryView,
    SessionDetailView,
    SessionExportView,
    SessionListItemView,
    SessionStudyView,
    SessionView,
    extended,
)
from backend.store.models import as_utc
from backend.store.repositories import SessionRepository, StudyRepository


def describe_session(db: Session, session_id: str) -> SessionDetailView:
    """The summary of one session, with its answer and candidate counts, and its study.

    A study's session says the study's name, its condition and this annotator's
    progress, and nothing of any other annotator (blind labelling).
    """
    row = get_session(db, session_id)
    n_answers = SessionRepository(db).count_answers(session_id)
    view = SessionView.of(
        row, n_answers=n_answers, n_candidates=len(session_candidates(db, session_id).ids)
    )
    study = None
    of_study = StudyRepository(db).study_of_session(session_id)
    if of_study is not None:
        study_row, invitation = of_study
        condition = next(
            c.name
            for c in StudyRepository(db).conditions(study_row.id)
            if c.id == invitation.condition_id
        )
        study = SessionStudyView(
            study_id=study_row.id,
            name=study_row.name,
            condition=condition,
            n_answers=n_answers,
            target_answers=study_row.target_answers,
        )
    return extended(view, SessionDetailView, study=study)


def list_sessions(db: Session) -> list[SessionListItemView]:
    """Every session's summary, newest first, with its dashboard figures.

    Each item adds ``convergence`` (of the weights snapshot stored with the latest
    answer; None before the first), ``last_activity`` (the latest answer's time, or
    the creation time) and ``median_response_ms`` (None when no answer has a
    response time): all read from stored rows, no belief is rebuilt.
    """
    out = []
    for s in SessionRepository(db).activity():
        view = SessionView.of(s.row, n_answers=s.n_answers, n_candidates=s.n_candidates)
        out.append(
            extended(
                view,
                SessionListItemView,
                convergence=None if s.convergence is None else min(1.0, max(0.0, s.convergence)),
                last_activity=as_utc(s.last_answer_at) or view.created_at,
                median_response_ms=float(np.median(s.response_ms)) if s.response_ms else None,
            )
        )
    return out


def export_session(db: Session, session_id: str) -> SessionExportView:
    """The whole record: candidates, queries, answers with timestamps, weights after each."""
    state = SessionState.load(db, session_id)
    row = state.row
    cands = session_candidates(db, session_id)
    snapshots = SessionRepository(db).snapshots(session_id)
    return SessionExportView(
        session=SessionView.of(row, n_answers=len(state.answered), n_candidates=len(cands.ids)),
        candidates=[
            ExportCandidateView(
                trajectory_id=cands.ids[k],
                index=k,
                points=cands.points[k],
                features=dict(zip(row.features, cands.features[k].tolist(), strict=True)),
            )
            for k in range(len(cands.ids))
        ],
        queries=[ExportQueryView.of(q, cands) for q in state.queries],
        answers=[
            ExportAnswerView.of(q, a, weights_after(db, state, a, snapshots))
            for q, a in state.answered
        ],
        weights=belief.weights_now(db, state),
    )


def delete_session(db: Session, session_id: str) -> None:
    """Delete a session with its candidates, queries, answers and snapshots."""
    runtime = runtime_of(db)
    get_session(db, session_id)
    with runtime.session_locks.hold(session_id):
        SessionRepository(db).delete(session_id)
        db.commit()
    runtime.candidates.discard(session_id)
    runtime.beliefs.forget(session_id)
