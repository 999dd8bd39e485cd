"""A session's belief: the steps and speculation it asks of the belief pool, as typed steps."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from sqlalchemy.orm import Session

from backend.learning.config import LearnerConfig
from backend.services.beliefs import Answer, BeliefStep, Selection, StepResult
from backend.services.runtime import runtime_of
from backend.services.sessions.candidates import session_candidates
from backend.services.sessions.state import SessionState
from backend.services.sessions.views import SessionWeightsView, WeightsView
from backend.store.models import LabelSession, QueryRow


def learner_of(row: LabelSession) -> LearnerConfig:
    """The learner the session was made with (stored with it; the thesis's for old sessions)."""
    return LearnerConfig.from_dict(row.learner)


def _step(
    row: LabelSession,
    features: NDArray[np.float64],
    answers: list[Answer],
    select: Selection | None,
    times: list[float | None] | None = None,
) -> BeliefStep:
    learner = learner_of(row)
    return BeliefStep(
        session_id=row.id,
        features=features,
        answers=tuple(answers),
        seed=row.seed,
        group_names=tuple(row.features),
        select=select,
        learner=learner,
        mode=row.mode,
        times=tuple(times or ()) if learner.user_model.response_time else (),
    )


def _selection(row: LabelSession, asked: set[frozenset[int]], index: int) -> Selection:
    return Selection.of_learner(learner_of(row), asked, index)


def step(
    db: Session,
    row: LabelSession,
    features: NDArray[np.float64],
    answers: list[Answer],
    *,
    next_index: int | None = None,
    asked: set[frozenset[int]] | None = None,
    times: list[float | None] | None = None,
) -> StepResult:
    """The belief after ``answers`` (all, oldest first) and, with ``next_index``, the next pair.

    Runs on the session's belief worker, which keeps the belief between answers
    (one sampler run per new answer) and replays the answers when it has none;
    the belief is deterministic from (answers, seed, learner), so both give the same.
    ``times`` (seconds per answer) count only for a learner that takes response times.
    """
    select = None
    if next_index is not None:
        select = _selection(row, asked or set(), next_index)
    return runtime_of(db).beliefs.step(_step(row, features, answers, select, times))


def result_now(db: Session, state: SessionState) -> StepResult:
    """The belief step after exactly the state's answers."""
    cands = session_candidates(db, state.row.id)
    return step(db, state.row, cands.features, state.answer_tuples(), times=state.answer_times())


def weights_now(db: Session, state: SessionState) -> WeightsView:
    """The weights after exactly the state's answers."""
    return WeightsView.of_summary(state.row.mode, result_now(db, state).summary)  # type: ignore[arg-type]


def weights_detail(db: Session, state: SessionState) -> SessionWeightsView:
    """The weights after the state's answers, with the annotator model and the learner."""
    summary = result_now(db, state).summary
    return SessionWeightsView.of_step(state.row, learner_of(state.row), summary)


def speculate(
    db: Session,
    row: LabelSession,
    features: NDArray[np.float64],
    answers: list[Answer],
    query: QueryRow,
    asked: set[frozenset[int]],
) -> None:
    """Let the session's worker work out what each answer to ``query`` would give, meanwhile."""
    pair = (query.a_index, query.b_index)
    select = _selection(row, asked | {frozenset(pair)}, query.index + 1)
    runtime_of(db).beliefs.speculate(_step(row, features, answers, None), pair, select)


def speculate_open(db: Session, state: SessionState, query: QueryRow) -> None:
    """Speculate on the answers to the open query ``query`` of ``state``."""
    cands = session_candidates(db, state.row.id)
    speculate(db, state.row, cands.features, state.answer_tuples(), query, state.asked(query.index))
