"""The labelling use cases: start a session, show its pair, take an answer, undo, read the weights.

The answers stored in the database are the session's truth. The belief over
the reward weights is a pure function of (candidate features, answers, seed,
the session's learner: ``sessions.learner``, a ``LearnerConfig``)
(``backend.learning`` is deterministic), so it is rebuilt from the stored
answers whenever this process does not hold it for exactly those answers --
after a restart, or when another worker took the last answer.

Answers to one session are serialised: within a process by a per-session lock,
across processes by the database (a row lock on the session where the database
has them, and the unique constraints on (session, query) of answers and on
(session, index) of queries, so two writers cannot both answer one query or
both add the next one). The loser of such a race re-reads and gets the
idempotent outcome (same choice: the stored answer) or a 409.

The request's vocabulary and bounds (modes, acquisitions, choices, 2 to
:data:`MAX_CANDIDATES` candidates) are checked once, at the API's edge; these
functions take them as typed. The learner's settings are checked once, by
``LearnerConfig.from_dict`` (:func:`learner_options`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.learning.candidates import given_candidates, make_candidates
from backend.learning.config import LearnerConfig
from backend.learning.optimizer import BATCH_METHODS
from backend.learning.user_model import Choice
from backend.planning import Mode
from backend.planning.features import FeatureKind, feature_names, features_matrix
from backend.services import passability, scenes
from backend.services.errors import ConflictError, SessionBusyError, SessionCompleteError, found
from backend.services.runtime import runtime_of
from backend.services.sessions import belief
from backend.services.sessions.candidates import keep_candidates, session_candidates
from backend.services.sessions.state import SessionState, missing, next_query
from backend.services.sessions.tokens import check_session_token, new_token
from backend.services.sessions.views import (
    AnswerView,
    CreatedSessionView,
    QueryView,
    SessionView,
    SessionWeightsView,
    UndoView,
    WeightsView,
    extended,
)
from backend.services.visibility import VisibilityParams, visibility_layers
from backend.store.models import (
    AnswerRow,
    CandidateRow,
    LabelSession,
    QueryRow,
    WeightSnapshot,
    as_utc,
    new_id,
    utcnow,
)
from backend.store.repositories import SessionRepository
from backend.world import World

MAX_CANDIDATES = 200
"""Most candidate trajectories a session may compare: 19,900 pairs, which the acquisition's
exhaustive search still scores within its benchmark's 300 ms."""

DEFAULT_BATCH_SIZE = 3
"""Pairs per batch when a session asks for a batch method without saying how many."""
MAX_BATCH_SIZE = 20
"""Most pairs per batch: a batch is chosen again for each of its queries (so that a replay
asks the same), and the diverse methods' cost grows fast with the batch."""

_RETRIES = 5


# ---------------------------------------------------------------------- creating
def check_enough_candidates(candidates: Sequence[Any], message: str | None) -> None:
    """A query needs two candidates: fewer is a ``ValueError`` saying what to change."""
    if len(candidates) < 2:
        raise ValueError(
            f"Only {len(candidates)} distinct trajectory could be made between the start and "
            f"the goal, and a query needs two; move them apart or into more open ground. "
            f"{message or ''}".strip()
        )


def mission_columns(
    start: Sequence[float], goal: Sequence[float], adversary: Sequence[float] | None
) -> dict[str, float | None]:
    """A mission's points as the columns a session's or a study's row stores them in."""
    return {
        "start_x": float(start[0]),
        "start_y": float(start[1]),
        "goal_x": float(goal[0]),
        "goal_y": float(goal[1]),
        "adversary_x": None if adversary is None else float(adversary[0]),
        "adversary_y": None if adversary is None else float(adversary[1]),
    }


def check_mission(
    db: Session,
    world: World,
    mode: Mode,
    start: Sequence[float],
    goal: Sequence[float],
    adversary: Sequence[float] | None,
) -> Any:
    """Refuse a start or goal the robot may not stand at (the planner's one check and its
    sentence), an adversary off the map, or concealment without an adversary; return the
    adversary's visibility layers of a concealment mission (None otherwise), which its
    candidates' features need. A session and a study check a mission here alike."""
    passability.check_standing(db, world, start, "start")
    passability.check_standing(db, world, goal, "goal")
    if mode == "concealment" and adversary is None:
        raise ValueError(
            "A concealment mission needs an adversary [x, y]: concealment is measured "
            "from where the adversary stands."
        )
    if adversary is None:
        return None
    world.grid.cell_of(adversary, "adversary")
    if mode != "concealment":
        return None
    params = VisibilityParams(adversary=(adversary[0], adversary[1]))
    return visibility_layers(db, world, params)


def described_candidates(
    world: World,
    mode: Mode,
    sight: Any,
    kind: FeatureKind,
    trajectories: Sequence[Sequence[Sequence[float]]],
    start: Sequence[float],
    goal: Sequence[float],
) -> list[Any]:
    """Given trajectories as candidates, resampled to the grid and described by the learner's
    features (``kind``)."""
    given = given_candidates(world, trajectories, start, goal, mode=mode, gamma=sight)
    if given and kind != "thesis":
        # The same resampled cells, described by the learner's features.
        given_features = features_matrix(
            world, [t.cells for t in given], mode, gamma=sight, kind=kind
        )
        given = [replace(t, features=f) for t, f in zip(given, given_features, strict=True)]
    return given


def learner_options(
    *,
    features: str | None = None,
    user_model: Mapping[str, Any] | None = None,
    acquisition: str | None = None,
    batch: str | None = None,
    batch_size: int | None = None,
    preset: LearnerConfig | None = None,
) -> LearnerConfig:
    """The learner a session asks for: a preset, with the options given set on it.

    Without a ``preset``, ``features`` picks it: "thesis" the thesis's learner
    (:meth:`LearnerConfig.thesis`), "metres" or nothing the best measured one
    (:meth:`LearnerConfig.default`); with one, ``features`` replaces its features.
    ``user_model`` sets some of the annotator model's settings (the rest keep the
    preset's); ``acquisition``, ``batch`` and ``batch_size`` replace the preset's (a
    batch method without a size asks :data:`DEFAULT_BATCH_SIZE` pairs at a time).

    Raises ``ValueError`` naming a bad value (``LearnerConfig.from_dict``'s sentences).
    """
    if preset is None:
        preset = LearnerConfig.thesis() if features == "thesis" else LearnerConfig.default()
    data = preset.to_dict()
    if features is not None:
        data["features"] = features
    if user_model is not None:
        if not isinstance(user_model, Mapping):
            raise ValueError(
                f"user_model is a JSON object of settings; got {type(user_model).__name__}."
            )
        data["user_model"] = {**data["user_model"], **dict(user_model)}
    if acquisition is not None:
        data["acquisition"] = acquisition
    if batch is not None:
        data["batch"] = batch
        data["batch_size"] = DEFAULT_BATCH_SIZE if batch_size is None else batch_size
    elif batch_size is not None:
        if batch_size != 1:
            raise ValueError(
                f"batch_size {batch_size} needs a batch method ({', '.join(BATCH_METHODS)}); "
                "without one, pairs are asked one at a time."
            )
    return LearnerConfig.from_dict(data)


def create_session(
    db: Session,
    *,
    scene_id: str,
    annotator: str,
    mode: Mode,
    start: Sequence[float],
    goal: Sequence[float],
    adversary: Sequence[float] | None = None,
    n_candidates: int = 15,
    learner: LearnerConfig | None = None,
    seed: int = 0,
    trajectories: Sequence[Sequence[Sequence[float]]] = (),
    shared: Sequence[Sequence[Sequence[float]]] | None = None,
    attach: Callable[[LabelSession], Sequence[object]] | None = None,
) -> CreatedSessionView:
    """Check the request against the world, make the candidates and the first query.

    ``learner`` (default :meth:`LearnerConfig.default`, the best measured one) says
    which features the candidates carry, which annotator model the belief assumes and
    how pairs are chosen; it is stored with the session, whose belief is rebuilt from
    its answers, this and ``seed``. ``trajectories`` ([[x, y], ...] each, a robot's
    recorded drives say) join the generated candidates, after them (indices
    ``n_candidates`` on), resampled to the grid
    (:func:`backend.learning.candidates.given_candidates`).

    ``shared`` (a study's candidate set, made once for every session of the study)
    replaces the generated candidates: the session compares exactly these, in this
    order. ``attach`` gives rows stored in the same transaction as the session (a
    study's invitation).

    Raises ``ValueError`` naming what is wrong: the start, goal or adversary off the
    map, the start or goal where the robot may not stand (the planner's own check and
    sentence), a concealment session without an adversary, a given trajectory that
    does not run from the start to the goal over drivable ground, fewer than two
    candidates possible between the start and goal, or candidates that all look the
    same to the learner's features.
    """
    config = LearnerConfig.default() if learner is None else learner
    world = scenes.get_world(db, scene_id)
    sight = check_mission(db, world, mode, start, goal, adversary)
    kind = config.features
    given = described_candidates(world, mode, sight, kind, trajectories, start, goal)
    if shared is not None:
        made_message = ""
        made_trajectories = described_candidates(world, mode, sight, kind, shared, start, goal)
    else:
        made = make_candidates(
            world, list(start), list(goal), k=n_candidates, seed=seed, mode=mode,
            gamma=None if sight is None else sight if kind == "metres" else sight.gamma,
            features=kind, cover_groups=config.cover_groups,
        )  # fmt: skip
        made_message, made_trajectories = made.message, made.trajectories
    candidates = [*made_trajectories, *given]
    check_enough_candidates(candidates, made_message)

    token, token_hash = new_token()
    row = LabelSession(
        id=new_id(),
        scene_id=scene_id,
        annotator=annotator,
        mode=mode,
        **mission_columns(start, goal, adversary),
        n_requested=n_candidates,
        acquisition=config.acquisition,
        seed=seed,
        token_hash=token_hash,
        features=list(feature_names(world, mode=mode, kind=kind)),
        learner=config.to_dict(),
        message=made_message or None,
        status="open",
    )
    repo = SessionRepository(db)
    repo.add(row)  # the session row first (flushed): candidates and queries refer to it
    features: NDArray[np.float64] = np.array(
        [np.asarray(t.features, np.float64) for t in candidates]
    )
    repo.add_children(
        *(
            CandidateRow(
                session_id=row.id,
                index=k,
                points=np.asarray(traj.points, np.float64).round(4).tolist(),
                features=features[k].tolist(),
            )
            for k, traj in enumerate(candidates)
        )
    )
    first = belief.step(db, row, features, [], next_index=0, asked=set())
    first_query = next_query(row, first.pair, 0)
    assert first_query is not None  # two or more candidates always leave a pair
    repo.add_children(first_query)
    if attach is not None:
        repo.add_children(*attach(row))
    db.commit()
    belief.speculate(db, row, features, [], first_query, set())
    keep_candidates(db, row.id)
    view = SessionView.of(row, n_answers=0, n_candidates=len(candidates))
    return extended(view, CreatedSessionView, token=token)


# ---------------------------------------------------------------------- the pair
def current_query(db: Session, session_id: str) -> QueryView:
    """The pair to show now; the same pair until it is answered.

    Records when it was first shown (for the answer's response time). Raises
    :class:`SessionCompleteError` when every pair of the candidates has been asked,
    :class:`SessionBusyError` when other writers kept changing the session meanwhile.
    """
    repo = SessionRepository(db)
    state = SessionState.load(db, session_id)
    q = state.open_query
    if q is None:
        q = _add_missing_query(db, session_id)
    if q.shown_at is None:
        # Only the first showing counts, even if two tabs ask at once.
        now = utcnow()
        recorded = repo.mark_shown(q.id, now)
        db.commit()
        if recorded:
            q.shown_at = now  # as stored (the row is not read back)
        else:
            # Another request showed it first, or the session was deleted meanwhile: re-read.
            q = found(repo.query(q.id, fresh=True), missing(session_id))
    beliefs = runtime_of(db).beliefs
    if beliefs.workers and not beliefs.is_speculating(session_id, q.index):
        # A server that has not seen this query yet (a restart) gets ready too; one that
        # another process is getting ready leaves it to that process, which holds the belief.
        if state.open_query is None or state.open_query.id != q.id:
            state = SessionState.load(db, session_id)
        belief.speculate_open(db, state, q)
    return QueryView.of(q, session_candidates(db, session_id))


def _add_missing_query(db: Session, session_id: str) -> QueryRow:
    """Select and store the next query when none is open (e.g. a write was interrupted)."""
    runtime = runtime_of(db)
    with runtime.session_locks.hold(session_id):
        for _ in range(_RETRIES):
            state = SessionState.load(db, session_id)
            if state.open_query is not None:
                return state.open_query
            cands = session_candidates(db, session_id)
            index = len(state.queries)
            result = belief.step(
                db, state.row, cands.features, state.answer_tuples(),
                next_index=index, asked=state.asked(), times=state.answer_times(),
            )  # fmt: skip
            q = next_query(state.row, result.pair, index, state.plan, state.queries)
            if q is None:
                if state.row.status != "complete":
                    state.row.status = "complete"
                    db.commit()
                if state.plan is not None and index >= state.plan.limit:
                    raise SessionCompleteError(
                        f"Session '{session_id}' is complete: it has the {state.plan.limit} "
                        "answers its study asks for. Thank you!"
                    )
                raise SessionCompleteError(
                    f"Session '{session_id}' is complete: every pair of its {len(cands.ids)} "
                    "candidates has been asked."
                )
            SessionRepository(db).add_children(q)
            try:
                db.commit()
                return q
            except IntegrityError:
                db.rollback()  # another process added it first: read it
    raise SessionBusyError(f"Session '{session_id}' is busy; try again in a second.")


# ---------------------------------------------------------------------- answering
def answer_query(
    db: Session, session_id: str, *, query_id: str, choice: Choice, token: str | None
) -> tuple[AnswerView, bool, bool]:
    """Store the answer to the current query; return (the answer, whether it is new, whether
    the session is a study's).

    ``token`` is the session's token (:class:`UnauthorizedError` otherwise). The same query
    answered again with the same choice returns the stored answer (new = False). Raises
    :class:`ConflictError` for another choice on an answered query, or a query that is not
    the current one.
    """
    with runtime_of(db).session_locks.hold(session_id):
        for _ in range(_RETRIES):
            try:
                return _answer_once(db, session_id, query_id, choice, token)
            except IntegrityError:
                # Another process answered or changed this session meanwhile: read again.
                db.rollback()
    raise SessionBusyError(f"Session '{session_id}' is busy; try again in a second.")


def _answer_once(
    db: Session, session_id: str, query_id: str, choice: Choice, token: str | None
) -> tuple[AnswerView, bool, bool]:
    repo = SessionRepository(db)
    # The session's row lock first: another process's answer to it waits for this one, then
    # reads it (the same answer again: the stored one; another: a conflict).
    state = SessionState.load(db, session_id, lock=True)
    row = state.row
    check_session_token(row, token)
    in_study = state.plan is not None
    q = next((q for q in state.queries if q.id == query_id), None)
    if q is not None and q.id in state.answers:
        existing = state.answers[q.id]
        if existing.choice != choice:
            raise ConflictError(
                f"Query '{query_id}' was already answered '{existing.choice}'; to change it, undo "
                f"it first (DELETE /api/sessions/{session_id}/answers/last)."
            )
        return AnswerView.of(existing, weights_after(db, state, existing)), False, in_study
    open_q = state.open_query
    if q is None or open_q is None or q.id != open_q.id:
        raise ConflictError(
            f"Query '{query_id}' is not the current query of session '{session_id}'; "
            f"GET /api/sessions/{session_id}/query for the pair to answer now."
        )

    now = utcnow()
    shown = as_utc(q.shown_at)
    response_ms = None if shown is None else (now - shown).total_seconds() * 1000.0
    cands = session_candidates(db, session_id)
    answers = [*state.answer_tuples(), (q.a_index, q.b_index, choice)]
    times = [*state.answer_times(), None if response_ms is None else response_ms / 1000.0]
    asked = state.asked()
    result = belief.step(
        db, row, cands.features, answers, next_index=q.index + 1, asked=asked, times=times
    )
    upcoming = next_query(row, result.pair, q.index + 1, state.plan, state.queries)

    answer = AnswerRow(
        id=new_id(),
        session_id=session_id,
        query_id=q.id,
        choice=choice,
        annotator=row.annotator,
        shown_at=q.shown_at,
        answered_at=now,
        response_ms=response_ms,
    )
    repo.add_children(answer)
    repo.flush()  # the unique (session, query) guard fires here
    weights = WeightsView.of_summary(row.mode, result.summary)  # type: ignore[arg-type]
    repo.add_children(weights.snapshot(row, answer.id))
    if upcoming is None:
        row.status = "complete"
    else:
        repo.add_children(upcoming)
    db.commit()
    if upcoming is not None:
        belief.speculate(db, row, cands.features, answers, upcoming, asked)
    return AnswerView.of(answer, weights), True, in_study


def weights_after(
    db: Session,
    state: SessionState,
    answer: AnswerRow,
    snapshots: Mapping[str, WeightSnapshot] | None = None,
) -> WeightsView:
    """The weights right after ``answer``: its stored snapshot (from ``snapshots``, by answer
    id, when given), or (if ever lost) recomputed from the answers up to it."""
    if snapshots is not None:
        snap = snapshots.get(answer.id)
    else:
        snap = SessionRepository(db).snapshot_of(answer.id)
    if snap is not None:
        return WeightsView.of_snapshot(state.row, snap)
    return _recomputed(db, state, answer)


def _recomputed(db: Session, state: SessionState, answer: AnswerRow) -> WeightsView:
    prefix = []
    for q, a in state.answered:
        prefix.append((q.a_index, q.b_index, a.choice))
        if a.id == answer.id:
            break
    cands = session_candidates(db, state.row.id)
    times = state.answer_times()[: len(prefix)]
    result = belief.step(db, state.row, cands.features, prefix, times=times)
    return WeightsView.of_summary(state.row.mode, result.summary)  # type: ignore[arg-type]


def undo_last_answer(db: Session, session_id: str) -> UndoView:
    """Remove the last answer; its query becomes the current one again.

    Raises :class:`ConflictError` when the session has no answer.
    """
    with runtime_of(db).session_locks.hold(session_id):
        state = SessionState.load(db, session_id)
        answered = state.answered
        if not answered:
            raise ConflictError(f"Session '{session_id}' has no answer to undo.")
        q, a = answered[-1]
        repo = SessionRepository(db)
        repo.lock(session_id)
        repo.take_back(session_id, q, a)
        db.commit()
        state = SessionState.load(db, session_id)
        weights = belief.weights_now(db, state)
        if state.open_query is not None:
            belief.speculate_open(db, state, state.open_query)
    return UndoView(
        undone_answer_id=a.id, query_id=q.id, n_answers=weights.n_answers, weights=weights
    )


# ---------------------------------------------------------------------- weights
def session_weights(db: Session, session_id: str) -> SessionWeightsView:
    """The belief's weights after every stored answer (skips included in ``n_answers``), with
    the annotator model it learned and the session's learner."""
    return belief.weights_detail(db, SessionState.load(db, session_id))


def session_weight_vector(
    db: Session, session_id: str
) -> tuple[LabelSession, NDArray[np.float64], FeatureKind]:
    """The session row, the weights to build its costmap layer with (in its feature order) and
    what they are weights of ("thesis": per group; "metres": per metre of each feature)."""
    state = SessionState.load(db, session_id)
    result = belief.result_now(db, state)
    kind = belief.learner_of(state.row).features
    return state.row, np.asarray(result.summary["weights"], np.float64), kind
