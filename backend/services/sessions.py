"""Labelling sessions: candidates, the pair to show now, answers, undo, weights and export.

The answers stored in the database are the session's truth. The belief over
the reward weights is a pure function of (candidate features, answers, seed)
(``backend.learning`` is deterministic), so it is rebuilt from the stored
answers whenever this process does not hold it for exactly those answers --
after a restart, or when another worker took the last answer.

Answers to one session are serialised: within a process by a per-session lock,
across processes by the database (a row lock on the session where the database
has them, and the unique constraints on (session, query) of answers and on
(session, index) of queries, so two writers cannot both answer one query or
both add the next one). The loser of such a race re-reads and gets the
idempotent outcome (same choice: the stored answer) or a 409.
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import secrets
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import delete, func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.learning.acquisition import ACQUISITIONS
from backend.learning.alignment import MODES
from backend.learning.user_model import CHOICES
from backend.services import scenes
from backend.services.beliefs import StepResult
from backend.services.errors import (
    ConflictError,
    SessionBusyError,
    SessionCompleteError,
    UnauthorizedError,
    stored_row,
)
from backend.services.runtime import runtime_of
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
from backend.world import World

log = logging.getLogger(__name__)

_RETRIES = 5


# ---------------------------------------------------------------------- tokens
def _hash_token(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def check_session_token(row: LabelSession, token: str | None) -> None:
    """Raise :class:`UnauthorizedError` unless ``token`` is the session's token."""
    if not token:
        raise UnauthorizedError(
            "Changing a session needs its token in the X-Session-Token header "
            "(it was returned when the session was created)."
        )
    if not hmac.compare_digest(_hash_token(token), row.token_hash):
        raise UnauthorizedError(f"The X-Session-Token is not the token of session '{row.id}'.")


# ---------------------------------------------------------------------- candidates
@dataclass(frozen=True)
class SessionCandidates:
    """A session's candidate trajectories as the services use them (immutable, cached)."""

    ids: tuple[str, ...]
    points: tuple[list[list[float]], ...]
    """Per candidate, [[x, y], ...] metres."""
    features: NDArray[np.float64]
    """(K, G) feature vectors in the session's feature order."""

    @property
    def n_pairs(self) -> int:
        k = len(self.ids)
        return k * (k - 1) // 2


def session_candidates(db: Session, session_id: str) -> SessionCandidates:
    """The candidates of a session (read once, then kept in memory)."""
    runtime = runtime_of(db)

    def load() -> SessionCandidates:
        rows = list(
            db.scalars(
                select(CandidateRow)
                .where(CandidateRow.session_id == session_id)
                .order_by(CandidateRow.index)
            )
        )
        return SessionCandidates(
            ids=tuple(r.id for r in rows),
            points=tuple(r.points for r in rows),
            features=np.array([r.features for r in rows], np.float64),
        )

    return runtime.candidates.get_or_make(session_id, load)


# ---------------------------------------------------------------------- belief
def weights_view(mode: str, summary: dict[str, Any]) -> dict[str, Any]:
    """The API's weights object from a belief summary (or a stored snapshot)."""
    return {
        "mode": mode,
        "features": list(summary["features"]),
        "mean": {g: float(v) for g, v in summary["mean"].items()},
        "std": {g: float(v) for g, v in summary["std"].items()},
        "n_answers": int(summary["n_answers"]),
        "convergence": float(min(1.0, max(0.0, summary["convergence"]))),
        "centred": bool(summary["centred"]),
        "uninformed": list(summary.get("uninformed", [])),
    }


def _snapshot_weights(row: LabelSession, snap: WeightSnapshot) -> dict[str, Any]:
    names = list(row.features)
    return weights_view(
        row.mode,
        {
            "features": names,
            "mean": dict(zip(names, snap.mean, strict=True)),
            "std": dict(zip(names, snap.std, strict=True)),
            "n_answers": snap.n_answers,
            "convergence": snap.convergence,
            "centred": snap.centred,
            "uninformed": snap.uninformed,
        },
    )


def _snapshot(row: LabelSession, answer_id: str, weights: dict[str, Any]) -> WeightSnapshot:
    return WeightSnapshot(
        session_id=row.id,
        answer_id=answer_id,
        n_answers=weights["n_answers"],
        mean=[weights["mean"][g] for g in row.features],
        std=[weights["std"][g] for g in row.features],
        convergence=weights["convergence"],
        centred=weights["centred"],
        uninformed=weights["uninformed"],
    )


# ---------------------------------------------------------------------- state
@dataclass
class _State:
    """A session as read from the database at one moment."""

    row: LabelSession
    queries: list[QueryRow]
    """Ordered by index."""
    answers: dict[str, AnswerRow]
    """By query id."""

    @property
    def open_query(self) -> QueryRow | None:
        """The query waiting for an answer: the last one, if unanswered."""
        if self.queries and self.queries[-1].id not in self.answers:
            return self.queries[-1]
        return None

    @property
    def answered(self) -> list[tuple[QueryRow, AnswerRow]]:
        return [(q, self.answers[q.id]) for q in self.queries if q.id in self.answers]

    def answer_tuples(self) -> list[tuple[int, int, str]]:
        """The answers as the belief takes them: (A's index, B's index, choice)."""
        return [(q.a_index, q.b_index, a.choice) for q, a in self.answered]

    def answer_ids(self) -> tuple[str, ...]:
        return tuple(a.id for _, a in self.answered)

    def asked(self) -> set[frozenset[int]]:
        return {frozenset((q.a_index, q.b_index)) for q in self.queries}


def get_session(db: Session, session_id: str) -> LabelSession:
    """The session row ``session_id``, or :class:`NotFoundError`."""
    return stored_row(
        db, LabelSession, session_id, f"There is no labelling session '{session_id}'."
    )


def _load_state(db: Session, session_id: str) -> _State:
    row = stored_row(
        db,
        LabelSession,
        session_id,
        f"There is no labelling session '{session_id}'.",
        populate_existing=True,
    )
    queries = list(
        db.scalars(
            select(QueryRow)
            .where(QueryRow.session_id == session_id)
            .order_by(QueryRow.index)
            .execution_options(populate_existing=True)
        )
    )
    answers = {
        a.query_id: a
        for a in db.scalars(
            select(AnswerRow)
            .where(AnswerRow.session_id == session_id)
            .execution_options(populate_existing=True)
        )
    }
    return _State(row=row, queries=queries, answers=answers)


def _lock_session_row(db: Session, session_id: str) -> None:
    """Take the session's row lock for this transaction (PostgreSQL; SQLite has one writer)."""
    db.execute(select(LabelSession.id).where(LabelSession.id == session_id).with_for_update())


def _step(
    db: Session,
    row: LabelSession,
    features: NDArray[np.float64],
    answers: list[tuple[int, int, str]],
    *,
    next_index: int | None = None,
    asked: set[frozenset[int]] | None = None,
) -> StepResult:
    """The belief after ``answers`` (all, oldest first) and, with ``next_index``, the next pair.

    Runs on the session's belief worker, which keeps the belief between answers
    (one sampler run per new answer) and replays the answers when it has none;
    the belief is deterministic from (answers, seed), so both give the same.
    """
    select = None
    if next_index is not None:
        select = {
            "acquisition": row.acquisition,
            "asked": sorted(sorted(int(x) for x in p) for p in (asked or set())),
            "index": next_index,
        }
    return runtime_of(db).beliefs.step(
        row.id, features, answers, seed=row.seed, group_names=row.features, select=select
    )


def _state_step(db: Session, state: _State) -> StepResult:
    """The belief for exactly the state's answers."""
    cands = session_candidates(db, state.row.id)
    return _step(db, state.row, cands.features, state.answer_tuples())


def _speculate(
    db: Session,
    row: LabelSession,
    features: NDArray[np.float64],
    answers: list[tuple[int, int, str]],
    query: QueryRow,
    asked: set[frozenset[int]],
) -> None:
    """Let the session's worker work out what each answer to ``query`` would give, meanwhile."""
    runtime_of(db).beliefs.speculate(
        row.id,
        features,
        answers,
        seed=row.seed,
        group_names=row.features,
        pair=(query.a_index, query.b_index),
        acquisition=row.acquisition,
        asked=[sorted(p) for p in asked | {frozenset((query.a_index, query.b_index))}],
        index=query.index,
    )


def _shown_sides(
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


# ---------------------------------------------------------------------- creating
@dataclass(frozen=True)
class CreatedSession:
    row: LabelSession
    token: str
    n_candidates: int


def create_session(
    db: Session,
    *,
    scene_id: str,
    annotator: str,
    mode: str,
    start: Sequence[float],
    goal: Sequence[float],
    adversary: Sequence[float] | None = None,
    n_candidates: int = 15,
    acquisition: str = "mutual_information",
    seed: int = 0,
) -> CreatedSession:
    """Validate the request against the world, make the candidates and the first query.

    Raises ``ValueError`` naming what is wrong: the start, goal or adversary off the
    map, the start or goal inside an obstacle, a concealment session without an
    adversary, or fewer than two candidates possible between the start and goal.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}; got '{mode}'.")
    if acquisition not in ACQUISITIONS:
        raise ValueError(
            f"acquisition must be one of {', '.join(ACQUISITIONS)}; got '{acquisition}'."
        )
    limit = runtime_of(db).settings.max_candidates
    if not 2 <= n_candidates <= limit:
        raise ValueError(f"n_candidates must be between 2 and {limit}; got {n_candidates}.")
    world = scenes.get_world(db, scene_id)
    scenes.check_passable(world, start, "start")
    scenes.check_passable(world, goal, "goal")
    gamma = None
    if mode == "concealment" and adversary is None:
        raise ValueError(
            "A concealment session needs an adversary [x, y]: concealment is measured "
            "from where the adversary stands."
        )
    if adversary is not None:
        scenes.check_point(world, adversary, "adversary")
        if mode == "concealment":
            vis = scenes.visibility_layers(
                db, world, scenes.VisibilityParams(adversary=(adversary[0], adversary[1]))
            )
            gamma = vis.gamma

    from backend.learning.candidates import make_candidates

    made = make_candidates(
        world, list(start), list(goal), k=n_candidates, seed=seed, mode=mode, gamma=gamma
    )
    trajectories = list(made.trajectories)
    if len(trajectories) < 2:
        raise ValueError(
            f"Only {len(trajectories)} distinct trajectory could be made between the start and "
            f"the goal, and a query needs two; move them apart or into more open ground. "
            f"{made.message or ''}".strip()
        )

    token = secrets.token_urlsafe(24)
    row = LabelSession(
        id=new_id(),
        scene_id=scene_id,
        annotator=annotator,
        mode=mode,
        start_x=float(start[0]),
        start_y=float(start[1]),
        goal_x=float(goal[0]),
        goal_y=float(goal[1]),
        adversary_x=None if adversary is None else float(adversary[0]),
        adversary_y=None if adversary is None else float(adversary[1]),
        n_requested=n_candidates,
        acquisition=acquisition,
        seed=seed,
        token_hash=_hash_token(token),
        features=list(world.group_names),
        message=made.message or None,
        status="open",
    )
    db.add(row)
    db.flush()  # the session row first: candidates and queries refer to it
    features = np.array([np.asarray(t.features, np.float64) for t in trajectories])
    for k, traj in enumerate(trajectories):
        db.add(
            CandidateRow(
                session_id=row.id,
                index=k,
                points=np.asarray(traj.points, np.float64).round(4).tolist(),
                features=features[k].tolist(),
            )
        )
    first = _step(db, row, features, [], next_index=0, asked=set())
    pair = _shown_sides(row, first.pair, 0)
    assert pair is not None  # two or more candidates always leave a pair
    first_query = QueryRow(
        session_id=row.id, index=0, a_index=pair[0], b_index=pair[1], swapped=pair[2]
    )
    db.add(first_query)
    db.commit()
    _speculate(db, row, features, [], first_query, set())
    # The annotator asks for the first pair right away: keep the candidates at hand.
    rows = list(
        db.scalars(
            select(CandidateRow)
            .where(CandidateRow.session_id == row.id)
            .order_by(CandidateRow.index)
        )
    )
    runtime_of(db).candidates.put(
        row.id,
        SessionCandidates(
            ids=tuple(r.id for r in rows), points=tuple(r.points for r in rows), features=features
        ),
    )
    return CreatedSession(row=row, token=token, n_candidates=len(trajectories))


# ---------------------------------------------------------------------- reading
def count_answers(db: Session, session_id: str) -> int:
    return int(
        db.scalar(
            select(func.count()).select_from(AnswerRow).where(AnswerRow.session_id == session_id)
        )
        or 0
    )


def session_summary(row: LabelSession, n_answers: int) -> dict[str, Any]:
    """The API's session summary."""
    return {
        "id": row.id,
        "scene_id": row.scene_id,
        "annotator": row.annotator,
        "mode": row.mode,
        "features": list(row.features),
        "start": [row.start_x, row.start_y],
        "goal": [row.goal_x, row.goal_y],
        "adversary": None if row.adversary_x is None else [row.adversary_x, row.adversary_y],
        "n_candidates": None,
        "requested": row.n_requested,
        "acquisition": row.acquisition,
        "seed": row.seed,
        "status": row.status,
        "n_answers": n_answers,
        "message": row.message,
        "created_at": as_utc(row.created_at),
    }


def describe_session(db: Session, session_id: str) -> dict[str, Any]:
    """The summary of one session, with its answer and candidate counts."""
    row = get_session(db, session_id)
    out = session_summary(row, count_answers(db, session_id))
    out["n_candidates"] = len(session_candidates(db, session_id).ids)
    return out


def list_sessions(db: Session) -> list[dict[str, Any]]:
    """Every session's summary, newest first, with its dashboard figures.

    Each item adds ``convergence`` (of the weights snapshot stored with the latest
    answer; None before the first), ``last_activity`` (the latest answer's time, or
    the creation time) and ``median_response_ms`` (None when no answer has a
    response time): all read from stored rows, no belief is rebuilt.
    """
    n_answers = dict(
        db.execute(select(AnswerRow.session_id, func.count()).group_by(AnswerRow.session_id)).all()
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
    out = []
    for row in rows:
        s = session_summary(row, int(n_answers.get(row.id, 0)))
        s["n_candidates"] = int(n_cands.get(row.id, 0))
        conv = convergence.get(row.id)
        s["convergence"] = None if conv is None else float(min(1.0, max(0.0, conv)))
        last = last_answer.get(row.id)
        s["last_activity"] = as_utc(last) if last is not None else s["created_at"]
        own = times.get(row.id)
        s["median_response_ms"] = float(np.median(own)) if own else None
        out.append(s)
    return out


def _query_view(db: Session, q: QueryRow) -> dict[str, Any]:
    cands = session_candidates(db, q.session_id)
    return {
        "query_id": q.id,
        "session_id": q.session_id,
        "index": q.index,
        "a": {"trajectory_id": cands.ids[q.a_index], "points": cands.points[q.a_index]},
        "b": {"trajectory_id": cands.ids[q.b_index], "points": cands.points[q.b_index]},
        "shown_at": as_utc(q.shown_at),
    }


def current_query(db: Session, session_id: str) -> dict[str, Any]:
    """The pair to show now; the same pair until it is answered.

    Records when it was first shown (for the answer's response time). Raises
    :class:`SessionCompleteError` when every pair of the candidates has been asked,
    :class:`SessionBusyError` when other writers kept changing the session meanwhile.
    """
    state = _load_state(db, session_id)
    q = state.open_query
    if q is None:
        q = _add_missing_query(db, session_id)
    if q.shown_at is None:
        now = utcnow()
        # Only the first showing counts, even if two tabs ask at once.
        db.execute(
            update(QueryRow)
            .where(QueryRow.id == q.id, QueryRow.shown_at.is_(None))
            .values(shown_at=now)
        )
        db.commit()
        # Re-read rather than refresh: the session may have been deleted meanwhile.
        q = stored_row(
            db, QueryRow, q.id, f"There is no labelling session '{session_id}'.",
            populate_existing=True,
        )  # fmt: skip
    if runtime_of(db).beliefs.workers and not runtime_of(db).beliefs.is_speculating(session_id):
        # A server that has not seen this query yet (a restart, another process) gets ready too.
        if state.open_query is None or state.open_query.id != q.id:
            state = _load_state(db, session_id)
        _speculate_open(db, state, q)
    return _query_view(db, q)


def _speculate_open(db: Session, state: _State, q: QueryRow) -> None:
    """Speculate on the answers to the open query ``q`` of ``state``."""
    asked = {frozenset((x.a_index, x.b_index)) for x in state.queries if x.index < q.index}
    cands = session_candidates(db, state.row.id)
    _speculate(db, state.row, cands.features, state.answer_tuples(), q, asked)


def _add_missing_query(db: Session, session_id: str) -> QueryRow:
    """Select and store the next query when none is open (e.g. a write was interrupted)."""
    runtime = runtime_of(db)
    with runtime.session_locks.hold(session_id):
        for _ in range(_RETRIES):
            state = _load_state(db, session_id)
            if state.open_query is not None:
                return state.open_query
            cands = session_candidates(db, session_id)
            index = len(state.queries)
            step = _step(
                db, state.row, cands.features, state.answer_tuples(),
                next_index=index, asked=state.asked(),
            )  # fmt: skip
            pair = _shown_sides(state.row, step.pair, index)
            if pair is None:
                if state.row.status != "complete":
                    state.row.status = "complete"
                    db.commit()
                raise SessionCompleteError(
                    f"Session '{session_id}' is complete: every pair of its {len(cands.ids)} "
                    "candidates has been asked."
                )
            q = QueryRow(
                session_id=session_id,
                index=index,
                a_index=pair[0],
                b_index=pair[1],
                swapped=pair[2],
            )
            db.add(q)
            try:
                db.commit()
                return q
            except IntegrityError:
                db.rollback()  # another process added it first: read it
    raise SessionBusyError(f"Session '{session_id}' is busy; try again in a second.")


# ---------------------------------------------------------------------- answering
def _answer_view(row: LabelSession, answer: AnswerRow, snap: WeightSnapshot) -> dict[str, Any]:
    return {
        "answer_id": answer.id,
        "query_id": answer.query_id,
        "choice": answer.choice,
        "n_answers": snap.n_answers,
        "weights": _snapshot_weights(row, snap),
    }


def answer_query(
    db: Session, session_id: str, *, query_id: str, choice: str
) -> tuple[dict[str, Any], bool]:
    """Store the answer to the current query; return (the answer, whether it is new).

    The same query answered again with the same choice returns the stored answer
    (new = False). Raises :class:`ConflictError` for another choice on an
    answered query, or a query that is not the current one.
    """
    if choice not in CHOICES:
        raise ValueError(f"choice must be one of {', '.join(CHOICES)}; got '{choice}'.")
    runtime = runtime_of(db)
    with runtime.session_locks.hold(session_id):
        for _ in range(_RETRIES):
            try:
                return _answer_once(db, session_id, query_id, choice)
            except IntegrityError:
                # Another process answered or changed this session meanwhile: read again.
                db.rollback()
    raise SessionBusyError(f"Session '{session_id}' is busy; try again in a second.")


def _answer_once(
    db: Session, session_id: str, query_id: str, choice: str
) -> tuple[dict[str, Any], bool]:
    state = _load_state(db, session_id)
    row = state.row
    q = next((q for q in state.queries if q.id == query_id), None)
    if q is not None and q.id in state.answers:
        existing = state.answers[q.id]
        if existing.choice != choice:
            raise ConflictError(
                f"Query '{query_id}' was already answered '{existing.choice}'; to change it, undo "
                f"it first (DELETE /api/sessions/{session_id}/answers/last)."
            )
        snap = db.scalar(select(WeightSnapshot).where(WeightSnapshot.answer_id == existing.id))
        if snap is None:  # written by every answer; rebuilt if ever lost
            snap = _snapshot_for(db, state, existing)
        return _answer_view(row, existing, snap), False
    open_q = state.open_query
    if q is None or open_q is None or q.id != open_q.id:
        raise ConflictError(
            f"Query '{query_id}' is not the current query of session '{session_id}'; "
            f"GET /api/sessions/{session_id}/query for the pair to answer now."
        )

    cands = session_candidates(db, session_id)
    answers = [*state.answer_tuples(), (q.a_index, q.b_index, choice)]
    answer_id = new_id()
    asked = state.asked()
    step = _step(db, row, cands.features, answers, next_index=q.index + 1, asked=asked)
    pair = _shown_sides(row, step.pair, q.index + 1)

    now = utcnow()
    shown = as_utc(q.shown_at)
    _lock_session_row(db, session_id)
    answer = AnswerRow(
        id=answer_id,
        session_id=session_id,
        query_id=q.id,
        choice=choice,
        annotator=row.annotator,
        shown_at=q.shown_at,
        answered_at=now,
        response_ms=None if shown is None else (now - shown).total_seconds() * 1000.0,
    )
    db.add(answer)
    db.flush()  # the unique (session, query) guard fires here
    snap = _snapshot(row, answer_id, weights_view(row.mode, step.summary))
    db.add(snap)
    next_query = None
    if pair is None:
        row.status = "complete"
    else:
        next_query = QueryRow(
            session_id=session_id,
            index=q.index + 1,
            a_index=pair[0],
            b_index=pair[1],
            swapped=pair[2],
        )
        db.add(next_query)
    db.commit()
    if next_query is not None:
        _speculate(db, row, cands.features, answers, next_query, asked)
    return _answer_view(row, answer, snap), True


def _snapshot_for(db: Session, state: _State, answer: AnswerRow) -> WeightSnapshot:
    """The weights right after ``answer``, recomputed from the answers up to it."""
    prefix = []
    for q, a in state.answered:
        prefix.append((q.a_index, q.b_index, a.choice))
        if a.id == answer.id:
            break
    cands = session_candidates(db, state.row.id)
    step = _step(db, state.row, cands.features, prefix)
    return _snapshot(state.row, answer.id, weights_view(state.row.mode, step.summary))


def undo_last_answer(db: Session, session_id: str) -> dict[str, Any]:
    """Remove the last answer; its query becomes the current one again.

    Raises :class:`ConflictError` when the session has no answer.
    """
    runtime = runtime_of(db)
    with runtime.session_locks.hold(session_id):
        state = _load_state(db, session_id)
        answered = state.answered
        if not answered:
            raise ConflictError(f"Session '{session_id}' has no answer to undo.")
        q, a = answered[-1]
        _lock_session_row(db, session_id)
        db.execute(
            delete(QueryRow).where(QueryRow.session_id == session_id, QueryRow.index > q.index)
        )
        db.execute(delete(WeightSnapshot).where(WeightSnapshot.answer_id == a.id))
        db.execute(delete(AnswerRow).where(AnswerRow.id == a.id))
        db.execute(update(QueryRow).where(QueryRow.id == q.id).values(shown_at=None))
        db.execute(update(LabelSession).where(LabelSession.id == session_id).values(status="open"))
        db.commit()
        state = _load_state(db, session_id)
        weights = weights_view(state.row.mode, _state_step(db, state).summary)
        if state.open_query is not None:
            _speculate_open(db, state, state.open_query)
    return {
        "undone_answer_id": a.id,
        "query_id": q.id,
        "n_answers": weights["n_answers"],
        "weights": weights,
    }


def session_weights(db: Session, session_id: str) -> dict[str, Any]:
    """The belief's weights after every stored answer (skips included in ``n_answers``)."""
    state = _load_state(db, session_id)
    return weights_view(state.row.mode, _state_step(db, state).summary)


def session_weight_vector(db: Session, session_id: str) -> tuple[LabelSession, NDArray[np.float64]]:
    """The session row and its mean weights (G,) in its feature order (for costmap layers)."""
    state = _load_state(db, session_id)
    mean = _state_step(db, state).summary["mean"]
    return state.row, np.array([mean[g] for g in state.row.features], np.float64)


# ---------------------------------------------------------------------- admin
def export_session(db: Session, session_id: str) -> dict[str, Any]:
    """The whole record: candidates, queries, answers with timestamps, weights after each."""
    state = _load_state(db, session_id)
    row = state.row
    cands = session_candidates(db, session_id)
    snaps = {
        s.answer_id: s
        for s in db.scalars(select(WeightSnapshot).where(WeightSnapshot.session_id == session_id))
    }
    summary = session_summary(row, len(state.answered))
    summary["n_candidates"] = len(cands.ids)
    return {
        "session": summary,
        "candidates": [
            {
                "trajectory_id": cands.ids[k],
                "index": k,
                "points": cands.points[k],
                "features": dict(zip(row.features, cands.features[k].tolist(), strict=True)),
            }
            for k in range(len(cands.ids))
        ],
        "queries": [
            {
                "query_id": q.id,
                "index": q.index,
                "a": cands.ids[q.a_index],
                "b": cands.ids[q.b_index],
                "a_index": q.a_index,
                "b_index": q.b_index,
                "swapped": q.swapped,
                "created_at": as_utc(q.created_at),
                "shown_at": as_utc(q.shown_at),
            }
            for q in state.queries
        ],
        "answers": [
            {
                "answer_id": a.id,
                "query_id": q.id,
                "index": q.index,
                "choice": a.choice,
                "annotator": a.annotator,
                "shown_at": as_utc(a.shown_at),
                "answered_at": as_utc(a.answered_at),
                "response_ms": a.response_ms,
                "weights": _answer_view(row, a, snaps.get(a.id) or _snapshot_for(db, state, a))[
                    "weights"
                ],
            }
            for q, a in state.answered
        ],
        "weights": session_weights(db, session_id),
    }


def delete_session(db: Session, session_id: str) -> None:
    """Delete a session with its candidates, queries, answers and snapshots."""
    runtime = runtime_of(db)
    get_session(db, session_id)
    with runtime.session_locks.hold(session_id):
        for table in (WeightSnapshot, AnswerRow, QueryRow, CandidateRow):
            db.execute(delete(table).where(table.session_id == session_id))
        db.execute(delete(LabelSession).where(LabelSession.id == session_id))
        db.commit()
    runtime.candidates.discard(session_id)
    runtime.beliefs.forget(session_id)


# ---------------------------------------------------------------------- viewer
@dataclass(frozen=True)
class QueryPair:
    """Everything needed to draw one query: the world, the mission and the two trajectories."""

    query_id: str
    session_id: str
    scene_id: str
    index: int
    mode: str
    world: World
    start: tuple[float, float]
    goal: tuple[float, float]
    adversary: tuple[float, float] | None
    a_trajectory_id: str
    b_trajectory_id: str
    a_points: NDArray[np.float64]
    """(N, 2) [x, y] metres of trajectory A (shown on the left, blue)."""
    b_points: NDArray[np.float64]
    """(M, 2) [x, y] metres of trajectory B (shown on the right, pink)."""
    shown_at: datetime | None


def get_query_pair(db: Session, query_id: str) -> QueryPair:
    """The pair of query ``query_id`` with its world, start, goal and adversary.

    Raises :class:`NotFoundError` for an unknown query id.
    """
    q = stored_row(db, QueryRow, query_id, f"There is no query '{query_id}'.")
    row = get_session(db, q.session_id)
    world = scenes.get_world(db, row.scene_id)
    cands = session_candidates(db, row.id)
    return QueryPair(
        query_id=q.id,
        session_id=row.id,
        scene_id=row.scene_id,
        index=q.index,
        mode=row.mode,
        world=world,
        start=(row.start_x, row.start_y),
        goal=(row.goal_x, row.goal_y),
        adversary=None if row.adversary_x is None else (row.adversary_x, row.adversary_y),  # type: ignore[arg-type]
        a_trajectory_id=cands.ids[q.a_index],
        b_trajectory_id=cands.ids[q.b_index],
        a_points=np.asarray(cands.points[q.a_index], np.float64).reshape(-1, 2),
        b_points=np.asarray(cands.points[q.b_index], np.float64).reshape(-1, 2),
        shown_at=as_utc(q.shown_at),
    )


def describe_query(db: Session, query_id: str) -> dict[str, Any]:
    """One query with its answer, if any (for the dashboard and the viewer page)."""
    q = stored_row(db, QueryRow, query_id, f"There is no query '{query_id}'.")
    view = _query_view(db, q)
    answer = db.scalar(select(AnswerRow).where(AnswerRow.query_id == query_id))
    view["answer"] = (
        None
        if answer is None
        else {
            "answer_id": answer.id,
            "choice": answer.choice,
            "answered_at": as_utc(answer.answered_at),
            "response_ms": answer.response_ms,
        }
    )
    return view
