"""Labelling sessions, queries, answers and weights."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from backend.api.schemas.common import NoNul, Point

Choice = Literal["a", "b", "equal", "skip"]
Acquisition = Literal[
    "mutual_information", "volume_removal", "disagreement", "regret", "thompson", "random"
]

_SESSION_EXAMPLE: Any = {
    "id": "9b1c2d3e4f5a6b7c8d9e0f1a2b3c4d5e",
    "scene_id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
    "annotator": "alice",
    "mode": "concealment",
    "features": [
        "tree_bush",
        "building_sidewalk_wall_fence",
        "water",
        "sand",
        "rock",
        "grass",
        "road",
    ],
    "start": [20.5, 30.5],
    "goal": [220.5, 200.5],
    "adversary": [128.0, 128.0],
    "n_candidates": 15,
    "requested": 15,
    "acquisition": "mutual_information",
    "seed": 0,
    "status": "open",
    "n_answers": 0,
    "message": None,
    "created_at": "2026-01-01T12:00:00Z",
}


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
    mode: Literal["traversability", "concealment"]
    start: Point
    goal: Point
    adversary: Point | None = Field(None, description="Required for concealment.")
    n_candidates: int = Field(15, ge=2, le=200, description="Candidate trajectories to compare.")
    acquisition: Acquisition = "mutual_information"
    seed: int = Field(
        0,
        ge=0,
        le=2**31 - 1,  # a 32-bit database integer; numpy refuses negative seeds
        description="Makes candidates, belief and queries reproducible.",
    )


class SessionPublic(BaseModel):
    model_config = ConfigDict(json_schema_extra={"examples": [_SESSION_EXAMPLE]})

    id: str
    scene_id: str
    annotator: str
    mode: str
    features: list[str] = Field(description="The group names, the order of every weight vector.")
    start: list[float]
    goal: list[float]
    adversary: list[float] | None
    n_candidates: int = Field(
        description="Candidates made (fewer than requested if the terrain allows no more)."
    )
    requested: int
    acquisition: str
    seed: int
    status: str = Field(
        description="'open' while pairs are left to ask, 'complete' when all were asked."
    )
    n_answers: int
    message: str | None = Field(description="Why fewer candidates than requested were made, if so.")
    created_at: datetime


class SessionListItem(SessionPublic):
    """A row of ``GET /api/sessions``: the summary plus what the dashboard shows at a glance."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    **_SESSION_EXAMPLE,
                    "n_answers": 12,
                    "convergence": 0.71,
                    "last_activity": "2026-01-01T12:09:41Z",
                    "median_response_ms": 4210.0,
                }
            ]
        }
    )

    convergence: float | None = Field(
        description="0..1, how collapsed the belief is after the last answer (the weights "
        "snapshot stored with it); null before the first answer."
    )
    last_activity: datetime = Field(
        description="When the latest answer was given, or the session created if none was."
    )
    median_response_ms: float | None = Field(
        description="Median time from showing a pair to its answer; null when no answer has one."
    )


class SessionCreated(SessionPublic):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{**_SESSION_EXAMPLE, "token": "q2cX...session-token"}]}
    )

    token: str = Field(description="Send it as X-Session-Token to answer or undo.")


class TrajectoryPublic(BaseModel):
    trajectory_id: str
    points: list[list[float]] = Field(description="[[x, y], ...] metres from start to goal.")


class QueryPublic(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "query_id": "5e6f7a8b9c0d1e2f3a4b5c6d7e8f9a0b",
                    "session_id": "9b1c2d3e4f5a6b7c8d9e0f1a2b3c4d5e",
                    "index": 0,
                    "a": {
                        "trajectory_id": "0a1b2c3d4e5f60718293a4b5c6d7e8f9",
                        "points": [[20.5, 30.5], [21.5, 31.5]],
                    },
                    "b": {
                        "trajectory_id": "1b2c3d4e5f60718293a4b5c6d7e8f90a",
                        "points": [[20.5, 30.5], [20.5, 31.5]],
                    },
                    "shown_at": "2026-01-01T12:00:05Z",
                }
            ]
        }
    )

    query_id: str
    session_id: str
    index: int = Field(description="0-based: the number of answers given before this query.")
    a: TrajectoryPublic = Field(description="Shown on the left (blue).")
    b: TrajectoryPublic = Field(description="Shown on the right (pink).")
    shown_at: datetime | None


class QueryAnswerPublic(BaseModel):
    answer_id: str
    choice: Choice
    answered_at: datetime
    response_ms: float | None


class QueryDetail(QueryPublic):
    answer: QueryAnswerPublic | None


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


_WEIGHTS_EXAMPLE: Any = {
    "mode": "traversability",
    "features": ["tree_bush", "water", "road"],
    "mean": {"tree_bush": -0.2, "water": -0.9, "road": 0.39},
    "std": {"tree_bush": 0.3, "water": 0.1, "road": 0.25},
    "n_answers": 4,
    "convergence": 0.42,
    "centred": True,
    "uninformed": [],
}


class WeightsPublic(BaseModel):
    model_config = ConfigDict(json_schema_extra={"examples": [_WEIGHTS_EXAMPLE]})

    mode: str
    features: list[str]
    mean: dict[str, float] = Field(description="Unit-norm reward weights; higher is better.")
    std: dict[str, float] = Field(description="Spread of the belief per group.")
    n_answers: int = Field(description="Every stored answer, skips included.")
    convergence: float = Field(ge=0, le=1, description="1 = the belief has collapsed.")
    centred: bool = Field(
        description=(
            "The weights sum to zero: with traversability features (shares of the path per "
            "group, summing to 1) only differences between groups can be learned."
        )
    )
    uninformed: list[str] = Field(
        description="Groups with the same share in every candidate: no answer can inform them."
    )


class AnswerPublic(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "answer_id": "7c8d9e0f1a2b3c4d5e6f7a8b9c0d1e2f",
                    "query_id": "5e6f7a8b9c0d1e2f3a4b5c6d7e8f9a0b",
                    "choice": "a",
                    "n_answers": 4,
                    "weights": _WEIGHTS_EXAMPLE,
                }
            ]
        }
    )

    answer_id: str
    query_id: str
    choice: Choice
    n_answers: int
    weights: WeightsPublic = Field(description="The weights right after this answer.")


class UndoPublic(BaseModel):
    undone_answer_id: str
    query_id: str = Field(description="The query that is current again.")
    n_answers: int
    weights: WeightsPublic


class ExportCandidate(BaseModel):
    trajectory_id: str
    index: int
    points: list[list[float]]
    features: dict[str, float]


class ExportQuery(BaseModel):
    query_id: str
    index: int
    a: str
    b: str
    a_index: int
    b_index: int
    swapped: bool = Field(description="The acquisition's pair was shown in the other order.")
    created_at: datetime
    shown_at: datetime | None


class ExportAnswer(BaseModel):
    answer_id: str
    query_id: str
    index: int
    choice: Choice
    annotator: str
    shown_at: datetime | None
    answered_at: datetime
    response_ms: float | None
    weights: WeightsPublic = Field(description="The weights right after this answer.")


class SessionExport(BaseModel):
    session: SessionPublic
    candidates: list[ExportCandidate]
    queries: list[ExportQuery]
    answers: list[ExportAnswer]
    weights: WeightsPublic = Field(description="The weights now.")
