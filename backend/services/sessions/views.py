"""What the session use cases return: frozen views of sessions, queries, answers and weights.

Each view names its fields once; the API's response schemas are built from these
classes (``backend.api.schemas``), and a field's ``metadata["doc"]`` is its
description there. The ``of`` constructors are the one place a row becomes a view.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from datetime import datetime
from typing import Any, TypeVar

from backend.learning.acquisition import Acquisition
from backend.learning.user_model import Choice
from backend.planning import Mode
from backend.services.sessions.candidates import SessionCandidates
from backend.store.models import (
    AnswerRow,
    LabelSession,
    QueryRow,
    SessionStatus,
    WeightSnapshot,
    as_utc,
)

V = TypeVar("V")


def extended(view: Any, cls: type[V], **more: Any) -> V:
    """``view`` as the larger view ``cls`` (a subclass), with the fields it adds."""
    return cls(**{f.name: getattr(view, f.name) for f in fields(view)}, **more)


# ---------------------------------------------------------------------- sessions
@dataclass(frozen=True)
class SessionView:
    """A labelling session's summary."""

    id: str
    scene_id: str
    annotator: str
    mode: Mode
    features: list[str] = field(
        metadata={"doc": "The group names, the order of every weight vector."}
    )
    start: list[float]
    goal: list[float]
    adversary: list[float] | None
    n_candidates: int = field(
        metadata={"doc": "Candidates made (fewer than requested if the terrain allows no more)."}
    )
    requested: int
    acquisition: Acquisition
    seed: int
    status: SessionStatus = field(
        metadata={"doc": "'open' while pairs are left to ask, 'complete' when all were asked."}
    )
    n_answers: int
    message: str | None = field(
        metadata={"doc": "Why fewer candidates than requested were made, if so."}
    )
    created_at: datetime

    @classmethod
    def of(cls, row: LabelSession, *, n_answers: int, n_candidates: int) -> SessionView:
        return cls(
            id=row.id,
            scene_id=row.scene_id,
            annotator=row.annotator,
            mode=row.mode,  # type: ignore[arg-type]  # stored from a Mode
            features=list(row.features),
            start=[row.start_x, row.start_y],
            goal=[row.goal_x, row.goal_y],
            adversary=None if row.adversary_x is None else [row.adversary_x, row.adversary_y],  # type: ignore[list-item]
            n_candidates=n_candidates,
            requested=row.n_requested,
            acquisition=row.acquisition,  # type: ignore[arg-type]  # stored from an Acquisition
            seed=row.seed,
            status=row.status,  # type: ignore[arg-type]  # stored from a SessionStatus
            n_answers=n_answers,
            message=row.message,
            created_at=as_utc(row.created_at),  # type: ignore[arg-type]  # never null
        )


@dataclass(frozen=True)
class SessionListItemView(SessionView):
    """A row of the sessions list: the summary plus what the dashboard shows at a glance."""

    convergence: float | None = field(
        metadata={
            "doc": "0..1, how collapsed the belief is after the last answer (the weights "
            "snapshot stored with it); null before the first answer."
        }
    )
    last_activity: datetime = field(
        metadata={"doc": "When the latest answer was given, or the session created if none was."}
    )
    median_response_ms: float | None = field(
        metadata={
            "doc": "Median time from showing a pair to its answer; null when no answer has one."
        }
    )


@dataclass(frozen=True)
class SessionStudyView:
    """The study a session belongs to, as its annotator sees it (nothing of other annotators)."""

    study_id: str
    name: str = field(metadata={"doc": "The study's name, shown on the label page."})
    condition: str = field(metadata={"doc": "The condition this session was assigned."})
    n_answers: int = field(metadata={"doc": "Answers this annotator has given."})
    target_answers: int = field(
        metadata={"doc": "Answers the study asks of each annotator; the session ends there."}
    )


@dataclass(frozen=True)
class SessionDetailView(SessionView):
    """A session's summary, with its study when it belongs to one."""

    study: SessionStudyView | None = field(
        metadata={"doc": "The study and this annotator's progress; null for a session of its own."}
    )


@dataclass(frozen=True)
class CreatedSessionView(SessionView):
    """A session just created: its summary and its token."""

    token: str = field(metadata={"doc": "Send it as X-Session-Token to answer or undo."})


# ---------------------------------------------------------------------- queries
@dataclass(frozen=True)
class TrajectoryView:
    trajectory_id: str
    points: list[list[float]] = field(metadata={"doc": "[[x, y], ...] metres from start to goal."})


@dataclass(frozen=True)
class QueryView:
    """The pair of one query."""

    query_id: str
    session_id: str
    index: int = field(metadata={"doc": "0-based: the number of answers given before this query."})
    a: TrajectoryView = field(metadata={"doc": "Shown on the left (blue)."})
    b: TrajectoryView = field(metadata={"doc": "Shown on the right (pink)."})
    shown_at: datetime | None

    @classmethod
    def of(cls, q: QueryRow, cands: SessionCandidates) -> QueryView:
        return cls(
            query_id=q.id,
            session_id=q.session_id,
            index=q.index,
            a=TrajectoryView(cands.ids[q.a_index], cands.points[q.a_index]),
            b=TrajectoryView(cands.ids[q.b_index], cands.points[q.b_index]),
            shown_at=as_utc(q.shown_at),
        )


@dataclass(frozen=True)
class QueryAnswerView:
    answer_id: str
    choice: Choice
    answered_at: datetime
    response_ms: float | None

    @classmethod
    def of(cls, answer: AnswerRow) -> QueryAnswerView:
        return cls(
            answer_id=answer.id,
            choice=answer.choice,  # type: ignore[arg-type]  # stored from a Choice
            answered_at=as_utc(answer.answered_at),  # type: ignore[arg-type]  # never null
            response_ms=answer.response_ms,
        )


@dataclass(frozen=True)
class QueryDetailView(QueryView):
    """One query with its answer, if it has one."""

    answer: QueryAnswerView | None


# ---------------------------------------------------------------------- weights
@dataclass(frozen=True)
class WeightsView:
    """The learned weights of a session (after every answer, or after one of them)."""

    mode: Mode
    features: list[str]
    mean: dict[str, float] = field(metadata={"doc": "Unit-norm reward weights; higher is better."})
    std: dict[str, float] = field(metadata={"doc": "Spread of the belief per group."})
    n_answers: int = field(metadata={"doc": "Every stored answer, skips included."})
    convergence: float = field(metadata={"doc": "1 = the belief has collapsed.", "ge": 0, "le": 1})
    centred: bool = field(
        metadata={
            "doc": "The weights sum to zero: with traversability features (shares of the path "
            "per group, summing to 1) only differences between groups can be learned."
        }
    )
    uninformed: list[str] = field(
        metadata={
            "doc": "Groups with the same share in every candidate: no answer can inform them."
        }
    )

    @classmethod
    def of_summary(cls, mode: Mode, summary: dict[str, Any]) -> WeightsView:
        """From a belief's summary (``SamplingBelief.summary``)."""
        return cls(
            mode=mode,
            features=list(summary["features"]),
            mean={g: float(v) for g, v in summary["mean"].items()},
            std={g: float(v) for g, v in summary["std"].items()},
            n_answers=int(summary["n_answers"]),
            convergence=float(min(1.0, max(0.0, summary["convergence"]))),
            centred=bool(summary["centred"]),
            uninformed=list(summary.get("uninformed", [])),
        )

    @classmethod
    def of_snapshot(cls, row: LabelSession, snap: WeightSnapshot) -> WeightsView:
        """From the snapshot stored with an answer."""
        names = list(row.features)
        return cls(
            mode=row.mode,  # type: ignore[arg-type]  # stored from a Mode
            features=names,
            mean=dict(zip(names, (float(v) for v in snap.mean), strict=True)),
            std=dict(zip(names, (float(v) for v in snap.std), strict=True)),
            n_answers=int(snap.n_answers),
            convergence=float(min(1.0, max(0.0, snap.convergence))),
            centred=bool(snap.centred),
            uninformed=list(snap.uninformed),
        )

    def snapshot(self, row: LabelSession, answer_id: str) -> WeightSnapshot:
        """The row that keeps these weights with the answer ``answer_id``."""
        return WeightSnapshot(
            session_id=row.id,
            answer_id=answer_id,
            n_answers=self.n_answers,
            mean=[self.mean[g] for g in row.features],
            std=[self.std[g] for g in row.features],
            convergence=self.convergence,
            centred=self.centred,
            uninformed=self.uninformed,
        )


@dataclass(frozen=True)
class AnswerView:
    """An answer as stored, with the weights right after it."""

    answer_id: str
    query_id: str
    choice: Choice
    n_answers: int
    weights: WeightsView = field(metadata={"doc": "The weights right after this answer."})

    @classmethod
    def of(cls, answer: AnswerRow, weights: WeightsView) -> AnswerView:
        return cls(
            answer_id=answer.id,
            query_id=answer.query_id,
            choice=answer.choice,  # type: ignore[arg-type]  # stored from a Choice
            n_answers=weights.n_answers,
            weights=weights,
        )


@dataclass(frozen=True)
class UndoView:
    """What undoing the last answer did."""

    undone_answer_id: str
    query_id: str = field(metadata={"doc": "The query that is current again."})
    n_answers: int
    weights: WeightsView


# ---------------------------------------------------------------------- export
@dataclass(frozen=True)
class ExportCandidateView:
    trajectory_id: str
    index: int
    points: list[list[float]]
    features: dict[str, float]


@dataclass(frozen=True)
class ExportQueryView:
    query_id: str
    index: int
    a: str
    b: str
    a_index: int
    b_index: int
    swapped: bool = field(metadata={"doc": "The acquisition's pair was shown in the other order."})
    created_at: datetime
    shown_at: datetime | None

    @classmethod
    def of(cls, q: QueryRow, cands: SessionCandidates) -> ExportQueryView:
        return cls(
            query_id=q.id,
            index=q.index,
            a=cands.ids[q.a_index],
            b=cands.ids[q.b_index],
            a_index=q.a_index,
            b_index=q.b_index,
            swapped=q.swapped,
            created_at=as_utc(q.created_at),  # type: ignore[arg-type]  # never null
            shown_at=as_utc(q.shown_at),
        )


@dataclass(frozen=True)
class ExportAnswerView:
    answer_id: str
    query_id: str
    index: int
    choice: Choice
    annotator: str
    shown_at: datetime | None
    answered_at: datetime
    response_ms: float | None
    weights: WeightsView = field(metadata={"doc": "The weights right after this answer."})

    @classmethod
    def of(cls, q: QueryRow, a: AnswerRow, weights: WeightsView) -> ExportAnswerView:
        return cls(
            answer_id=a.id,
            query_id=q.id,
            index=q.index,
            choice=a.choice,  # type: ignore[arg-type]  # stored from a Choice
            annotator=a.annotator,
            shown_at=as_utc(a.shown_at),
            answered_at=as_utc(a.answered_at),  # type: ignore[arg-type]  # never null
            response_ms=a.response_ms,
            weights=weights,
        )


@dataclass(frozen=True)
class SessionExportView:
    """The whole record of a session."""

    session: SessionView
    candidates: list[ExportCandidateView]
    queries: list[ExportQueryView]
    answers: list[ExportAnswerView]
    weights: WeightsView = field(metadata={"doc": "The weights now."})
