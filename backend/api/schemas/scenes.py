"""Scenes: what a client sends to make one and what it gets back."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, StringConstraints

from backend.api.schemas.common import Metres, NoNul, Point
from backend.api.schemas.costmaps import Inflation
from backend.api.schemas.public import public_model
from backend.services.passability import PassabilityView
from backend.services.recordings import RecordedTrajectoryView, RecordingView
from backend.services.scenes import SceneView
from backend.services.visibility import VisibilityParams, VisibilityView
from backend.sight import SIGHT_DEFAULTS, SightParams
from backend.world.demo import MAX_SIZE, MIN_SIZE
from backend.world.grid import MIN_RESOLUTION


class DemoSpec(BaseModel):
    """The built-in demo world: deterministic from its seed and size."""

    seed: int = Field(0, examples=[7])
    size: int = Field(256, ge=MIN_SIZE, le=MAX_SIZE, description="Cells a side.", examples=[256])
    resolution: float = Field(
        1.0, ge=MIN_RESOLUTION, le=100, allow_inf_nan=False, description="Metres per cell."
    )


class SceneCreate(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"name": "demo", "demo": {"seed": 7, "size": 256}}]}
    )

    name: Annotated[str, NoNul] = Field("", max_length=200)
    demo: DemoSpec


class VisibilityRequest(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "adversary": [128.0, 128.0],
                    "eye_height": 1.5,
                    "target_height": 1.0,
                    "exclusion_radius": 10.0,
                }
            ]
        }
    )

    adversary: Point
    eye_height: Metres = Field(
        SIGHT_DEFAULTS.eye_height,
        ge=0,
        le=1000,
        description="Metres above the adversary's cell surface.",
    )
    target_height: Metres = Field(
        SIGHT_DEFAULTS.target_height,
        ge=0,
        le=1000,
        description="Metres above each target cell's ground.",
    )
    exclusion_radius: Metres = Field(
        SIGHT_DEFAULTS.exclusion_radius,
        ge=0,
        le=100000,
        description="Concealers nearer than this to the adversary do not count.",
    )

    def params(self) -> VisibilityParams:
        """The visibility service's parameters of this request."""
        return VisibilityParams(
            adversary=(self.adversary[0], self.adversary[1]),
            sight=SightParams(self.eye_height, self.target_height, self.exclusion_radius),
        )


PointName = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9_. -]{1,40}$")]


class PassabilityRequest(BaseModel):
    """Named points to check before planning or labelling (e.g. start, goal)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "points": {"start": [20.5, 30.5], "goal": [220.5, 200.5]},
                    "connect": [["start", "goal"]],
                }
            ]
        }
    )

    points: dict[PointName, Point] = Field(
        min_length=1,
        max_length=32,
        description="Name -> [x, y]; the names come back in `problems`.",
    )
    inflation: Inflation | None = Field(
        None, description="The robot's inflation (default: a Clearpath Warthog's)."
    )
    connect: list[tuple[PointName, PointName]] = Field(
        default_factory=list,
        max_length=8,
        description="Pairs [from, to] of point names that a path must also join (planned over "
        "the obstacles alone); an unreachable pair is a problem named 'from->to'.",
        examples=[[["start", "goal"]]],
    )


ScenePublic = public_model(
    SceneView,
    name="ScenePublic",
    examples=[
        SceneView(
            id="3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
            name="demo",
            width=256,
            height=256,
            resolution=1.0,
            origin=[0.0, 0.0],
            classes=["tree", "bush", "grass", "water"],
            groups={"tree_bush": ["tree", "bush"], "water": ["water"]},
            lethal=["building"],
            source="demo",
            attribution="",
            created_at=datetime(2026, 1, 1, 12, 0, tzinfo=UTC),
            fingerprint="9c1d4e7f0a2b5c8d1e4f7a0b3c6d9e2f5a8b1c4d7e0f3a6b9c2d5e8f1a4b7c0d",
        )
    ],
)
VisibilityPublic = public_model(
    VisibilityView,
    name="VisibilityPublic",
    examples=[
        VisibilityView(
            visible_fraction=0.31,
            image="/api/scenes/3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b/visibility.png?x=128&y=128"
            "&eye_height=1.5&target_height=1&exclusion_radius=10",
        )
    ],
)
PassabilityPublic = public_model(
    PassabilityView,
    name="PassabilityPublic",
    examples=[
        PassabilityView(ok=True, problems={}),
        PassabilityView(
            ok=False,
            problems={
                "goal": "The goal [40.5, 12.5] (cell row 243, col 40) is inside an obstacle "
                "(building); move it onto free ground."
            },
        ),
    ],
)
RecordedTrajectoryPublic = public_model(RecordedTrajectoryView, name="RecordedTrajectoryPublic")
RecordingPublic = public_model(
    RecordingView,
    name="RecordingPublic",
    examples=[
        RecordingView(
            [
                RecordedTrajectoryView(
                    topic="/odom",
                    msgtype="nav_msgs/msg/Odometry",
                    frame="map",
                    points=[[20.5, 30.5], [21.5, 31.5], [22.5, 31.5]],
                    length_m=2.47,
                    duration_s=2.0,
                    n_poses=41,
                )
            ]
        )
    ],
)
