"""Studies: the requests (checked here, once, with the core's vocabularies) and the responses,
built from the study service's views (:mod:`backend.services.studies`)."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.api.schemas.common import NoNul, Point
from backend.api.schemas.public import public_model
from backend.api.schemas.sessions import (
    GIVEN_TRAJECTORIES_DOC,
    GivenTrajectory,
    check_candidate_total,
)
from backend.learning.acquisition import Acquisition
from backend.learning.config import LearnerConfig
from backend.learning.optimizer import BatchMethod
from backend.planning import Mode
from backend.planning.features import FeatureKind
from backend.services.sessions import MAX_BATCH_SIZE, MAX_CANDIDATES
from backend.services.studies import (
    DEFAULT_REPEATS,
    MAX_SEED,
    AgreementView,
    AnnotatorProgressView,
    AnnotatorWeightsView,
    ConditionView,
    CurvePointView,
    CurveView,
    FitStatusView,
    InvitationView,
    PairAgreementView,
    PooledWeightsView,
    StudyAnswerView,
    StudyCandidateView,
    StudyExportView,
    StudyView,
)

MAX_TARGET_ANSWERS = 1000
"""The most answers a study may ask of one annotator."""
MAX_CONDITIONS = 12
MAX_INVITATIONS = 200
"""The most annotators one request may invite."""

Name = Annotated[str, NoNul, Field(min_length=1, max_length=200)]


# ---------------------------------------------------------------------- requests
class ConditionCreate(BaseModel):
    """A condition: a name and the learner options of its sessions (as POST /api/sessions
    takes them; left out, the default learner)."""

    name: Name
    acquisition: Acquisition | None = Field(
        None, description="How its sessions choose the next pair (default: the learner's)."
    )
    features: FeatureKind | None = Field(
        None, description="'metres' (or left out) the best measured learner; 'thesis' the thesis's."
    )
    user_model: dict[str, Any] | None = Field(
        None, description="Settings of the annotator model, as POST /api/sessions takes them."
    )
    batch: BatchMethod | None = Field(None, description="Ask pairs in batches (see sessions).")
    batch_size: int | None = Field(None, ge=1, le=MAX_BATCH_SIZE)


class StudyCreate(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "name": "hill crossing",
                    "scene_id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
                    "mode": "traversability",
                    "start": [20.5, 30.5],
                    "goal": [220.5, 200.5],
                    "n_candidates": 15,
                    "target_answers": 30,
                    "repeats": 2,
                    "conditions": [
                        {"name": "mi", "features": "thesis", "acquisition": "mutual_information"},
                        {"name": "random", "features": "thesis", "acquisition": "random"},
                    ],
                    "seed": 0,
                }
            ]
        }
    )

    name: Name
    scene_id: str
    mode: Mode
    start: Point
    goal: Point
    adversary: Point | None = Field(None, description="Required for concealment.")
    n_candidates: int = Field(
        15, ge=2, le=MAX_CANDIDATES, description="Candidates made once, shared by every session."
    )
    target_answers: int = Field(
        30, ge=1, le=MAX_TARGET_ANSWERS, description="Answers asked of each annotator."
    )
    repeats: int = Field(
        DEFAULT_REPEATS,
        ge=0,
        le=MAX_TARGET_ANSWERS // 2,
        description="Earlier pairs each session asks again, sides mirrored, to measure "
        "consistency (at most half of the answers after the first two).",
    )
    conditions: list[ConditionCreate] = Field(
        default_factory=list,
        max_length=MAX_CONDITIONS,
        description="Assigned in balance as annotators are invited; none: one condition "
        "'default' with the default learner. The shared candidates are made for the first "
        "condition's learner, and the pooled model assumes it.",
    )
    seed: int = Field(
        0, ge=0, le=MAX_SEED, description="Makes candidates and sessions reproducible."
    )
    trajectories: list[GivenTrajectory] = Field(
        default_factory=list, max_length=MAX_CANDIDATES, description=GIVEN_TRAJECTORIES_DOC
    )

    @model_validator(mode="after")
    def _within_max_candidates(self) -> StudyCreate:
        check_candidate_total(self.n_candidates, self.trajectories, "a study")
        return self


class InvitationCreate(BaseModel):
    model_config = ConfigDict(json_schema_extra={"examples": [{"annotators": ["alice", "bob"]}]})

    annotators: list[Name] = Field(min_length=1, max_length=MAX_INVITATIONS)


# ---------------------------------------------------------------------- examples
_WHEN = datetime(2026, 1, 1, 12, 0, tzinfo=UTC)
_STUDY_ID = "5d4c3b2a1f0e9d8c7b6a5f4e3d2c1b0a"
_SESSION_ID = "9b1c2d3e4f5a6b7c8d9e0f1a2b3c4d5e"
_FEATURES = ["tree_bush", "water", "road"]
_THESIS = LearnerConfig.thesis().to_dict()
_STUDY = StudyView(
    id=_STUDY_ID,
    name="hill crossing",
    scene_id="3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
    mode="traversability",
    features=_FEATURES,
    start=[20.5, 30.5],
    goal=[220.5, 200.5],
    adversary=None,
    n_candidates=15,
    requested=15,
    target_answers=30,
    repeats=2,
    seed=0,
    message=None,
    conditions=[
        ConditionView("mi", "mutual_information", "thesis", _THESIS, 1, 12),
        ConditionView("random", "random", "thesis", {**_THESIS, "acquisition": "random"}, 0, 0),
    ],
    n_annotators=1,
    n_answers=12,
    progress=[AnnotatorProgressView("alice", _SESSION_ID, "mi", 12, 30, False)],
    created_at=_WHEN,
)
_MEAN = {"tree_bush": -0.2, "water": -0.9, "road": 0.39}
_STD = {"tree_bush": 0.3, "water": 0.1, "road": 0.25}
_WEIGHTS = PooledWeightsView(
    mode="traversability",
    features=_FEATURES,
    mean=_MEAN,
    std=_STD,
    weights=_MEAN,
    feature_kind="thesis",
    n_annotators=1,
    n_answers=12,
    annotators={"alice": AnnotatorWeightsView(_SESSION_ID, "mi", 12, _MEAN, 0.93, 11.2, 0.04)},
    uninformed=[],
)
_ANSWER = StudyAnswerView(
    study=_STUDY_ID,
    condition="mi",
    annotator="alice",
    session=_SESSION_ID,
    query="5e6f7a8b9c0d1e2f3a4b5c6d7e8f9a0b",
    index=0,
    trajectories="3;7",
    a_index=3,
    b_index=7,
    choice="a",
    repeat=False,
    repeat_of=None,
    shown_at=_WHEN,
    answered_at=datetime(2026, 1, 1, 12, 0, 4, tzinfo=UTC),
    response_ms=4210.0,
)

# ---------------------------------------------------------------------- responses
ConditionPublic = public_model(ConditionView, name="StudyConditionPublic")
AnnotatorProgressPublic = public_model(AnnotatorProgressView, name="AnnotatorProgressPublic")
StudyPublic = public_model(StudyView, name="StudyPublic", examples=[_STUDY])
InvitationPublic = public_model(
    InvitationView,
    name="InvitationPublic",
    examples=[
        InvitationView(
            "alice",
            _SESSION_ID,
            "q2cX...session-token",
            f"/label?session={_SESSION_ID}&token=q2cX...session-token",
            "mi",
        )
    ],
)
AnnotatorWeightsPublic = public_model(AnnotatorWeightsView, name="AnnotatorWeightsPublic")
PooledWeightsPublic = public_model(
    PooledWeightsView, name="PooledWeightsPublic", examples=[_WEIGHTS]
)
FitStatusPublic = public_model(
    FitStatusView,
    name="FitStatusPublic",
    examples=[
        FitStatusView(
            ready=False, n_answers=241, message="Updating the pooled weights to 241 answers..."
        )
    ],
)
PairAgreementPublic = public_model(PairAgreementView, name="PairAgreementPublic")
AgreementPublic = public_model(
    AgreementView,
    name="AgreementPublic",
    examples=[
        AgreementView(
            krippendorff_alpha=0.62,
            n_units=9,
            pairs=[PairAgreementView("alice", "bob", 9, 0.78)],
            consistency={"alice": 1.0, "bob": 0.5},
        )
    ],
)
CurvePointPublic = public_model(CurvePointView, name="CurvePointPublic")
CurvePublic = public_model(
    CurveView,
    name="CurvePublic",
    examples=[
        CurveView(
            mode="traversability",
            features=_FEATURES,
            conditions={"mi": [CurvePointView(12, _MEAN, _STD)]},
        )
    ],
)
StudyAnswerPublic = public_model(StudyAnswerView, name="StudyAnswerPublic", examples=[_ANSWER])
StudyCandidatePublic = public_model(StudyCandidateView, name="StudyCandidatePublic")
StudyExport = public_model(
    StudyExportView,
    name="StudyExport",
    examples=[
        StudyExportView(
            study=_STUDY,
            candidates=[
                StudyCandidateView(0, [[20.5, 30.5], [21.5, 31.5]], dict.fromkeys(_FEATURES, 1 / 3))
            ],
            answers=[_ANSWER],
            weights=_WEIGHTS,
        )
    ],
)
