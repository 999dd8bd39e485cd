"""Scenes: what a client sends to make one and what it gets back."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, StringConstraints

from backend.api.schemas.common import Metres, NoNul, Point
from backend.api.schemas.costmaps import Inflation
from backend.world.grid import MIN_RESOLUTION


class DemoSpec(BaseModel):
    """The built-in demo world: deterministic from its seed and size."""

    seed: int = Field(0, examples=[7])
    size: int = Field(256, ge=64, le=2048, description="Cells a side.", examples=[256])
    resolution: float = Field(
        1.0, ge=MIN_RESOLUTION, le=100, allow_inf_nan=False, description="Metres per cell."
    )


class SceneCreate(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"name": "demo", "demo": {"seed": 7, "size": 256}}]}
    )

    name: Annotated[str, NoNul] = Field("", max_length=200)
    demo: DemoSpec


class ScenePublic(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
                    "name": "demo",
                    "width": 256,
                    "height": 256,
                    "resolution": 1.0,
                    "origin": [0.0, 0.0],
                    "classes": ["tree", "bush", "grass", "water"],
                    "groups": {"tree_bush": ["tree", "bush"], "water": ["water"]},
                    "lethal": ["building"],
                    "source": "demo",
                    "attribution": "",
                    "created_at": "2026-01-01T12:00:00Z",
                }
            ]
        }
    )

    id: str
    name: str
    width: int
    height: int
    resolution: float
    origin: list[float]
    classes: list[str]
    groups: dict[str, list[str]]
    lethal: list[str]
    source: str = Field(description="'demo' or 'upload'.")
    attribution: str = Field("", description="Credit owed for the map data; show it with the map.")
    created_at: datetime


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
        1.5, ge=0, le=1000, description="Metres above the adversary's cell surface."
    )
    target_height: Metres = Field(
        1.0, ge=0, le=1000, description="Metres above each target cell's ground."
    )
    exclusion_radius: Metres = Field(
        10.0,
        ge=0,
        le=100000,
        description="Concealers nearer than this to the adversary do not count.",
    )


class VisibilityPublic(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "visible_fraction": 0.31,
                    "image": "/api/scenes/3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b/visibility.png?x=128&y=128&eye_height=1.5&target_height=1&exclusion_radius=10",
                }
            ]
        }
    )

    visible_fraction: float = Field(description="Share of the map's cells the adversary sees.")
    image: str = Field(description="URL of a PNG: the visible cells tinted over the terrain.")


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


class PassabilityPublic(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"ok": True, "problems": {}},
                {
                    "ok": False,
                    "problems": {
                        "goal": "The goal [40.5, 12.5] (cell row 243, col 40) is inside an "
                        "obstacle (building); move it onto free ground."
                    },
                },
            ]
        }
    )

    ok: bool = Field(description="True when the robot may stand at every point.")
    problems: dict[str, str] = Field(
        description="Name -> one sentence saying what is wrong there; empty when ok."
    )
