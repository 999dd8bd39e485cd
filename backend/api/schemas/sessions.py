"""Labelling sessions, queries, answers and weights.

The requests are checked here, once, with the core's own vocabularies (modes,
acquisitions, choices) and the session service's bound on candidates; the
responses are the session service's views (:mod:`backend.services.sessions.views`).
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.api.schemas.common import NoNul, Point
from backend.api.schemas.public import public_model
from backend.learning.acquisition import Acquisition
from backend.learning.config import LearnerConfig
from backend.learning.optimizer import BatchMethod
from backend.learning.user_model import Choice
from backend.planning import Mode
from backend.planning.features import FeatureKind
from backend.services.sessions import DEFAULT_BATCH_SIZE, MAX_BATCH_SIZE, MAX_CANDIDATES
from backend.services.sessions.views import (
    AnswerView,
    CreatedSessionView,
    EstimateView,
    ExportAnswerView,
    ExportCandidateView,
    ExportQueryView,
    LearnerView,
    QueryAnswerView,
    QueryDetailView,
    QueryView,
    SessionExportView,
    SessionListItemView,
    SessionView,
    SessionWeightsView,
    TrajectoryView,
    UndoView,
    UserModelView,
    WeightsView,
    extended,
)

MAX_POINTS = 100_000
"""The most points of one given candidate trajectory."""


# ---------------------------------------------------------------------- requests
class SessionCreate(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "scene_id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
                    "annotator": "alice",
                    "mode": "concealment",
                    "start": [20.5, 30.5],
                    "goal": [220.5, 200.5],
                    "adversary": [128.0, 128.0],
                    "n_candidates": 15,
                    "seed": 0,
                },
                {
                    "scene_id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
                    "annotator": "bob",
                    "mode": "traversability",
                    "start": [20.5, 30.5],
                    "goal": [220.5, 200.5],
                    "features": "metres",
                    "user_model": {"lapse": 0.05, "infer_beta": True},
                    "acquisition": "easy_information",
                    "batch": "medoids",
                    "batch_size": 3,
                },
                {
                    "scene_id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
                    "annotator": "carol",
                    "mode": "traversability",
                    "start": [20.5, 30.5],
                    "goal": [220.5, 200.5],
                    "features": "thesis",
                    "acquisition": "mutual_information",
                },
            ]
        }
    )

    scene_id: str
    annotator: Annotated[str, NoNul] = Field(min_length=1, max_length=200)
    mode: Mode
    start: Point
    goal: Point
    adversary: Point | None = Field(None, description="Required for concealment.")
    n_candidates: int = Field(
        15, ge=2, le=MAX_CANDIDATES, description="Candidate trajectories to compare."
    )
    acquisition: Acquisition | None = Field(
        None,
        description="How the next pair is chosen; default the learner's: 'easy_information' "
        "(information weighed against how easy the pair is to answer) for the default "
        "learner, 'mutual_information' with `features: \"thesis\"`.",
    )
    features: FeatureKind | None = Field(
        None,
        description="The learner: 'metres' (or left out) the best measured one (metres on each "
        "group, a robust annotator model, easy questions); 'thesis' the thesis's learner "
        "(shares of the path per group, a fixed rationality, mutual information). The other "
        "options below change the chosen learner's settings. (The response's `features` is "
        "the list of feature names; its `feature_kind` is this.)",
    )
    user_model: dict[str, Any] | None = Field(
        None,
        description="Settings of the annotator model the belief assumes, each optional (the "
        "rest keep the learner's): `beta` (rationality, > 0, or its prior's centre), "
        "`infer_beta` (true/false), `lapse` (probability of a random click, 0 <= lapse < 1), "
        "`equal_margin` (the 'about equal' margin, >= 0), `infer_margin` (true/false), "
        "`response_time` (use answer times as evidence; metres features only).",
        examples=[{"lapse": 0.1, "infer_beta": True, "beta": 20, "equal_margin": 0.02}],
    )
    batch: BatchMethod | None = Field(
        None,
        description="Ask pairs in batches chosen together for diversity: 'greedy', 'medoids' "
        "or 'dpp'; left out, one pair at a time.",
    )
    batch_size: int | None = Field(
        None,
        ge=1,
        le=MAX_BATCH_SIZE,
        description=f"Pairs per batch (with `batch`; default {DEFAULT_BATCH_SIZE}).",
    )
    seed: int = Field(
        0,
        ge=0,
        le=2**31 - 1,  # a 32-bit database integer; numpy refuses negative seeds
        description="Makes candidates, belief and queries reproducible.",
    )
    trajectories: list[Annotated[list[Point], Field(min_length=2, max_length=MAX_POINTS)]] = Field(
        default_factory=list,
        max_length=MAX_CANDIDATES,
        description="Extra candidates beside the n_candidates generated ones (a robot's "
        "recorded drives, e.g. the `points` of POST /api/scenes/{id}/trajectories): each "
        "[[x, y], ...] from near the start to near the goal (within 5 % of their distance, "
        "at least 3 cells), crossing no obstacle; resampled to the grid and shown among the "
        "generated candidates, after them in the export. Generated and given together are "
        f"at most {MAX_CANDIDATES}.",
    )

    @model_validator(mode="after")
    def _within_max_candidates(self) -> SessionCreate:
        total = self.n_candidates + len(self.trajectories)
        if total > MAX_CANDIDATES:
            raise ValueError(
                f"{self.n_candidates} generated and {len(self.trajectories)} given candidates "
                f"make {total}; a session compares at most {MAX_CANDIDATES}."
            )
        return self


class AnswerCreate(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [{"query_id": "5e6f7a8b9c0d1e2f3a4b5c6d7e8f9a0b", "choice": "a"}]
        }
    )

    query_id: str
    choice: Choice = Field(
        description="'a' (left is better), 'b', 'equal' (about equal) or 'skip'."
    )


# ---------------------------------------------------------------------- examples
_WHEN = datetime(2026, 1, 1, 12, 0, tzinfo=UTC)
_GROUPS = [
    "tree_bush",
    "building_sidewalk_wall_fence",
    "water",
    "sand",
    "rock",
    "grass",
    "road",
]
_SESSION = SessionView(
    id="9b1c2d3e4f5a6b7c8d9e0f1a2b3c4d5e",
    scene_id="3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
    annotator="alice",
    mode="concealment",
    features=_GROUPS,
    start=[20.5, 30.5],
    goal=[220.5, 200.5],
    adversary=[128.0, 128.0],
    n_candidates=15,
    requested=15,
    acquisition="easy_information",
    seed=0,
    status="open",
    n_answers=0,
    message=None,
    created_at=_WHEN,
    feature_kind="metres",
    feature_names=[*_GROUPS, "relief", "exposed"],
    learner=LearnerView.of(LearnerConfig.default()),
)
_QUERY = QueryView(
    query_id="5e6f7a8b9c0d1e2f3a4b5c6d7e8f9a0b",
    session_id=_SESSION.id,
    index=0,
    a=TrajectoryView("0a1b2c3d4e5f60718293a4b5c6d7e8f9", [[20.5, 30.5], [21.5, 31.5]]),
    b=TrajectoryView("1b2c3d4e5f60718293a4b5c6d7e8f90a", [[20.5, 30.5], [20.5, 31.5]]),
    shown_at=datetime(2026, 1, 1, 12, 0, 5, tzinfo=UTC),
)
_WEIGHTS = WeightsView(
    mode="traversability",
    features=["tree_bush", "water", "road"],
    mean={"tree_bush": -0.2, "water": -0.9, "road": 0.39},
    std={"tree_bush": 0.3, "water": 0.1, "road": 0.25},
    n_answers=4,
    convergence=0.42,
    centred=True,
    uninformed=[],
)
_ANSWER = QueryAnswerView(
    answer_id="7c8d9e0f1a2b3c4d5e6f7a8b9c0d1e2f",
    choice="a",
    answered_at=datetime(2026, 1, 1, 12, 0, 9, tzinfo=UTC),
    response_ms=4210.0,
)

_SESSION_WEIGHTS = SessionWeightsView(
    mode="traversability",
    features=["tree_bush", "water", "road", "ungrouped"],
    mean={"tree_bush": -0.45, "water": -0.7, "road": -0.25, "ungrouped": -0.5},
    std={"tree_bush": 0.08, "water": 0.1, "road": 0.05, "ungrouped": 0.09},
    n_answers=12,
    convergence=0.93,
    centred=False,
    uninformed=["water"],
    feature_kind="metres",
    costmap_weights={"tree_bush": -1.8, "water": -2.8, "road": -1.0, "ungrouped": -2.0},
    beta=EstimateView(mean=23.5, std=6.1, inferred=True),
    lapse=0.1,
    equal_margin=EstimateView(mean=0.021, std=0.007, inferred=True),
    uninformed_groups=["water"],
    learner=LearnerView.of(LearnerConfig.default()),
)

# ---------------------------------------------------------------------- responses
UserModelPublic = public_model(UserModelView, name="UserModelPublic")
LearnerPublic = public_model(LearnerView, name="LearnerPublic")
EstimatePublic = public_model(EstimateView, name="EstimatePublic")
SessionPublic = public_model(SessionView, name="SessionPublic", examples=[_SESSION])
SessionListItem = public_model(
    SessionListItemView,
    name="SessionListItem",
    examples=[
        extended(
            _SESSION,
            SessionListItemView,
            convergence=0.71,
            last_activity=datetime(2026, 1, 1, 12, 9, 41, tzinfo=UTC),
            median_response_ms=4210.0,
        )
    ],
)
SessionCreated = public_model(
    CreatedSessionView,
    name="SessionCreated",
    examples=[extended(_SESSION, CreatedSessionView, token="q2cX...session-token")],
)
TrajectoryPublic = public_model(TrajectoryView, name="TrajectoryPublic")
QueryPublic = public_model(QueryView, name="QueryPublic", examples=[_QUERY])
QueryAnswerPublic = public_model(QueryAnswerView, name="QueryAnswerPublic", examples=[_ANSWER])
QueryDetail = public_model(
    QueryDetailView,
    name="QueryDetail",
    examples=[extended(_QUERY, QueryDetailView, answer=_ANSWER)],
)
WeightsPublic = public_model(WeightsView, name="WeightsPublic", examples=[_WEIGHTS])
SessionWeightsPublic = public_model(
    SessionWeightsView, name="SessionWeightsPublic", examples=[_SESSION_WEIGHTS]
)
AnswerPublic = public_model(
    AnswerView,
    name="AnswerPublic",
    examples=[
        AnswerView(
            answer_id=_ANSWER.answer_id,
            query_id=_QUERY.query_id,
            choice="a",
            n_answers=4,
            weights=_WEIGHTS,
        )
    ],
)
UndoPublic = public_model(
    UndoView,
    name="UndoPublic",
    examples=[
        UndoView(
            undone_answer_id=_ANSWER.answer_id,
            query_id=_QUERY.query_id,
            n_answers=4,
            weights=_WEIGHTS,
        )
    ],
)
ExportCandidate = public_model(ExportCandidateView, name="ExportCandidate")
ExportQuery = public_model(ExportQueryView, name="ExportQuery")
ExportAnswer = public_model(ExportAnswerView, name="ExportAnswer")
_CANDIDATE = ExportCandidateView(
    trajectory_id=_QUERY.a.trajectory_id,
    index=0,
    points=_QUERY.a.points,
    features={"tree_bush": 0.5, "water": 0.0, "road": 0.5},
)
SessionExport = public_model(
    SessionExportView,
    name="SessionExport",
    examples=[
        SessionExportView(
            session=_SESSION,
            candidates=[_CANDIDATE],
            queries=[
                ExportQueryView(
                    query_id=_QUERY.query_id,
                    index=0,
                    a=_QUERY.a.trajectory_id,
                    b=_QUERY.b.trajectory_id,
                    a_index=0,
                    b_index=1,
                    swapped=False,
                    created_at=_WHEN,
                    shown_at=_QUERY.shown_at,
                )
            ],
            answers=[
                ExportAnswerView(
                    answer_id=_ANSWER.answer_id,
                    query_id=_QUERY.query_id,
                    index=0,
                    choice="a",
                    annotator="alice",
                    shown_at=_QUERY.shown_at,
                    answered_at=_ANSWER.answered_at,
                    response_ms=_ANSWER.response_ms,
                    weights=_WEIGHTS,
                )
            ],
            weights=_WEIGHTS,
        )
    ],
)
