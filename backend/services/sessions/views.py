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
from backend.learning.config import LearnerConfig, UserModelConfig
from backend.learning.optimizer import BatchMethod
from backend.learning.user_model import Choice
from backend.planning import Mode
from backend.planning.features import FeatureKind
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


def session_groups(row: LabelSession, learner: LearnerConfig) -> list[str]:
    """The scene's groups among a session's features (all of them, with thesis features)."""
    names = list(row.features)
    extra = 0 if learner.features == "thesis" else 1 if row.mode == "traversability" else 2
    return names[: len(names) - extra]


# ---------------------------------------------------------------------- learners
@dataclass(frozen=True)
class UserModelView:
    """The annotator model a session's belief assumes (``LearnerConfig.user_model``)."""

    beta: float = field(metadata={"doc": "Rationality, or the centre of its prior when inferred."})
    infer_beta: bool = field(metadata={"doc": "The rationality is inferred per session."})
    lapse: float = field(metadata={"doc": "Probability that an answer is a random click."})
    equal_margin: float = field(
        metadata={
            "doc": "The 'about equal' margin, or the centre of its prior: with metres features a "
            "relative cost difference (0.02: within 2 % looks the same), with thesis features "
            "in log-odds units; 0 = no 'equal'."
        }
    )
    infer_margin: bool = field(
        metadata={"doc": "The margin is inferred (from how often the person says 'equal')."}
    )
    response_time: bool = field(
        metadata={"doc": "Each answer's response time counts as evidence of how clear it was."}
    )

    @classmethod
    def of(cls, um: UserModelConfig) -> UserModelView:
        return cls(
            beta=um.beta,
            infer_beta=um.infer_beta,
            lapse=um.lapse,
            equal_margin=um.equal_margin,
            infer_margin=um.infer_margin,
            response_time=um.response_time,
        )


@dataclass(frozen=True)
class LearnerView:
    """How a session learns (``LearnerConfig``): rebuilt with it from the answers after a restart."""

    features: FeatureKind = field(
        metadata={
            "doc": "What a candidate's feature vector is: 'thesis' (the share of the path on each "
            "group) or 'metres' (the metres on each group: a path's cost on a costmap)."
        }
    )
    user_model: UserModelView
    acquisition: Acquisition
    batch: BatchMethod | None = field(
        metadata={"doc": "Null: one pair at a time; else how each batch of pairs is chosen."}
    )
    batch_size: int
    cover_groups: bool = field(
        metadata={"doc": "The candidates cross every group the map allows (the rest reported)."}
    )
    ratio_prior: bool = field(
        metadata={"doc": "Metres features: a priori no metre costs more than a costmap can say."}
    )

    @classmethod
    def of(cls, config: LearnerConfig) -> LearnerView:
        return cls(
            features=config.features,
            user_model=UserModelView.of(config.user_model),
            acquisition=config.acquisition,
            batch=config.batch,
            batch_size=config.batch_size,
            cover_groups=config.cover_groups,
            ratio_prior=config.ratio_prior,
        )


# ---------------------------------------------------------------------- sessions
@dataclass(frozen=True)
class SessionView:
    """A labelling session's summary."""

    id: str
    scene_id: str
    annotator: str
    mode: Mode
    features: list[str] = field(
        metadata={"doc": "The group names (the first features of every weight vector)."}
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
    feature_kind: FeatureKind = field(
        metadata={"doc": "The learner's features ('thesis' or 'metres'), as `learner.features`."}
    )
    feature_names: list[str] = field(
        metadata={
            "doc": "Every feature, the order of every weight vector: the groups, and with metres "
            "features 'ungrouped' (traversability) or 'relief' and 'exposed' (concealment)."
        }
    )
    learner: LearnerView

    @classmethod
    def of(cls, row: LabelSession, *, n_answers: int, n_candidates: int) -> SessionView:
        learner = LearnerConfig.from_dict(row.learner)
        return cls(
            id=row.id,
            scene_id=row.scene_id,
            annotator=row.annotator,
            mode=row.mode,  # type: ignore[arg-type]  # stored from a Mode
            features=session_groups(row, learner),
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
            feature_kind=learner.features,
            feature_names=list(row.features),
            learner=LearnerView.of(learner),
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
            "doc": "Features with the same value in every candidate: no answer can inform them."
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
class EstimateView:
    """A setting of the annotator model as the belief holds it: fixed, or inferred."""

    mean: float
    std: float = field(metadata={"doc": "0 when the setting is fixed."})
    inferred: bool


@dataclass(frozen=True)
class SessionWeightsView(WeightsView):
    """The learned weights after every answer, with what the belief learned about the annotator."""

    feature_kind: FeatureKind
    costmap_weights: dict[str, float] = field(
        metadata={
            "doc": "The weights a costmap of this session is built with: the mean (thesis "
            "features), or minus each feature's cost per metre relative to the cheapest "
            "(metres features; within the costmap's 1..3 range)."
        }
    )
    beta: EstimateView = field(
        metadata={"doc": "The annotator's rationality: how consistently the answers follow costs."}
    )
    lapse: float = field(metadata={"doc": "The probability of a random click the belief allows."})
    equal_margin: EstimateView = field(
        metadata={
            "doc": "The 'about equal' margin (relative cost difference with metres features)."
        }
    )
    uninformed_groups: list[str] = field(
        metadata={
            "doc": "The scene's groups the candidates could not inform (no candidate differs on "
            "them): their weight is the prior's, not the annotator's."
        }
    )
    learner: LearnerView

    @classmethod
    def of_step(
        cls, row: LabelSession, learner: LearnerConfig, summary: dict[str, Any]
    ) -> SessionWeightsView:
        """From a belief step's summary (:func:`backend.services.beliefs` adds the weights to
        plan with and the spreads of the annotator model to ``SamplingBelief.summary``)."""
        base = WeightsView.of_summary(row.mode, summary)  # type: ignore[arg-type]  # a Mode
        names = list(row.features)
        groups = set(session_groups(row, learner))
        rationality = summary["rationality"]
        return extended(
            base,
            cls,
            feature_kind=learner.features,
            costmap_weights=dict(zip(names, (float(v) for v in summary["weights"]), strict=True)),
            beta=EstimateView(
                mean=float(summary["beta_mean"]),
                std=float(summary["beta_std"]),
                inferred=bool(rationality["inferred"]),
            ),
            lapse=float(summary["lapse"]),
            equal_margin=EstimateView(
                mean=float(summary["equal_margin_mean"]),
                std=float(summary["equal_margin_std"]),
                inferred=learner.user_model.infer_margin,
            ),
            uninformed_groups=[g for g in base.uninformed if g in groups],
            learner=LearnerView.of(learner),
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
