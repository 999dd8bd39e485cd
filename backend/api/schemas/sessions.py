"""Labelling sessions, queries, answers and weights.

The requests are checked here, once, with the core's own vocabularies (modes,
acquisitions, choices) and the session service's bound on candidates; the
responses are the session service's views (:mod:`backend.services.sessions.views`).
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.api.schemas.common import NoNul, Point
from backend.api.schemas.public import public_model
from backend.learning.acquisition import Acquisition
from backend.learning.user_model import Choice
from backend.planning import Mode
from backend.services.sessions import MAX_CANDIDATES
from backend.services.sessions.views import (
    AnswerView,
    CreatedSessionView,
    ExportAnswerView,
    ExportCandidateView,
    ExportQueryView,
    QueryAnswerView,
    QueryDetailView,
    QueryView,
    SessionDetailView,
    SessionExportView,
    SessionListItemView,
    SessionStudyView,
    SessionView,
    TrajectoryView,
    UndoView,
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
                    "acquisition": "mutual_information",
                    "seed": 0,
                }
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
    acquisition: Acquisition = "mutual_information"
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
_SESSION = SessionView(
    id="9b1c2d3e4f5a6b7c8d9e0f1a2b3c4d5e",
    scene_id="3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
    annotator="alice",
    mode="concealment",
    features=[
        "tree_bush",
        "building_sidewalk_wall_fence",
        "water",
        "sand",
        "rock",
        "grass",
        "road",
    ],
    start=[20.5, 30.5],
    goal=[220.5, 200.5],
    adversary=[128.0, 128.0],
    n_candidates=15,
    requested=15,
    acquisition="mutual_information",
    seed=0,
    status="open",
    n_answers=0,
    message=None,
    created_at=_WHEN,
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

# ---------------------------------------------------------------------- responses
SessionPublic = public_model(SessionView, name="SessionPublic", examples=[_SESSION])
SessionStudyPublic = public_model(
    SessionStudyView,
    name="SessionStudyPublic",
    examples=[SessionStudyView("5d4c3b2a1f0e9d8c7b6a5f4e3d2c1b0a", "hill crossing", "mi", 12, 30)],
)
SessionDetail = public_model(
    SessionDetailView,
    name="SessionDetail",
    examples=[
        extended(_SESSION, SessionDetailView, study=None),
        extended(
            _SESSION,
            SessionDetailView,
            study=SessionStudyView(
                "5d4c3b2a1f0e9d8c7b6a5f4e3d2c1b0a", "hill crossing", "mi", 12, 30
            ),
        ),
    ],
)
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
