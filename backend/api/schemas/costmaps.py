"""Costmaps, missions (plans) and IOC fits."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.api.schemas.common import Metres, Point


class LayerSource(BaseModel):
    """Where a layer's weights come from: exactly one of a session, an IOC fit or explicit weights."""

    session_id: str | None = Field(
        None, description="Use this labelling session's learned weights."
    )
    ioc_id: str | None = Field(None, description="Use the weights of this IOC fit.")
    weights: dict[str, float] | None = Field(
        None,
        description="Reward weight for every group of the scene, none left out "
        "(higher = preferred); a missing or unknown group is a 400 naming it.",
    )

    @model_validator(mode="after")
    def _exactly_one(self) -> LayerSource:
        given = [k for k in ("session_id", "ioc_id", "weights") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("A layer takes exactly one of session_id, ioc_id or weights.")
        return self


class Context(BaseModel):
    """How much each layer counts in the combined cost."""

    traversability: float = Field(0.5, ge=0, le=1, allow_inf_nan=False)
    concealment: float = Field(0.5, ge=0, le=1, allow_inf_nan=False)


class Inflation(BaseModel):
    """Nav2 inflation around lethal cells (defaults: a Clearpath Warthog footprint)."""

    inscribed_radius: Metres = Field(0.69, ge=0, le=100)
    inflation_radius: Metres = Field(2.5, ge=0, le=1000)
    cost_scaling_factor: Metres = Field(3.0, ge=0, le=1000)


class CostmapFields(BaseModel):
    """What a costmap is made of (also accepted inline by ``POST /api/plan``)."""

    traversability: LayerSource | None = None
    concealment: LayerSource | None = None
    adversary: Point | None = Field(
        None, description="Required when the concealment weight is above 0."
    )
    context: Context | None = Field(
        None,
        description="Layer weights; by default 0.5/0.5 with both layers, 1/0 or 0/1 with one.",
    )
    inflation: Inflation = Field(default_factory=lambda: Inflation.model_validate({}))


_COSTMAP_REQUEST: Any = {
    "scene_id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
    "traversability": {"session_id": "9b1c2d3e4f5a6b7c8d9e0f1a2b3c4d5e"},
    "concealment": {
        "weights": {"tree_bush": 1.0, "building_sidewalk_wall_fence": 0.8, "grass": -0.5}
    },
    "adversary": [128.0, 128.0],
    "context": {"traversability": 0.5, "concealment": 0.5},
    "inflation": {"inscribed_radius": 0.69, "inflation_radius": 2.5, "cost_scaling_factor": 3.0},
}


class CostmapCreate(CostmapFields):
    model_config = ConfigDict(json_schema_extra={"examples": [_COSTMAP_REQUEST]})

    scene_id: str


class CostmapPublic(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "id": "2d3e4f5a6b7c8d9e0f1a2b3c4d5e6f7a",
                    "scene_id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
                    "width": 256,
                    "height": 256,
                    "stats": {"mean": 61.2, "lethal_fraction": 0.08, "inscribed_fraction": 0.03},
                    "context": {"traversability": 0.5, "concealment": 0.5},
                    "png": "/api/costmaps/2d3e4f5a6b7c8d9e0f1a2b3c4d5e6f7a.png",
                    "npy": "/api/costmaps/2d3e4f5a6b7c8d9e0f1a2b3c4d5e6f7a.npy",
                    "ros_zip": "/api/costmaps/2d3e4f5a6b7c8d9e0f1a2b3c4d5e6f7a/ros.zip",
                }
            ]
        }
    )

    id: str
    scene_id: str
    width: int
    height: int
    stats: dict[str, Any]
    context: Context
    png: str
    npy: str
    ros_zip: str


class PlanCreate(CostmapFields):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "scene_id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
                    "start": [20.5, 30.5],
                    "goal": [220.5, 200.5],
                    "costmap_id": "2d3e4f5a6b7c8d9e0f1a2b3c4d5e6f7a",
                },
                {**_COSTMAP_REQUEST, "start": [20.5, 30.5], "goal": [220.5, 200.5]},
            ]
        }
    )

    scene_id: str
    start: Point
    goal: Point
    costmap_id: str | None = Field(
        None, description="Plan on this costmap; else give its fields inline."
    )


class PlanPublic(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "path": [[20.5, 30.5], [21.5, 31.5], [220.5, 200.5]],
                    "length_m": 281.4,
                    "unconcealed_fraction": 0.12,
                    "cost": 15234.0,
                    "failure": None,
                    "planning_ms": 8.1,
                    "mission_id": "4f5a6b7c8d9e0f1a2b3c4d5e6f7a8b9c",
                    "costmap_id": "2d3e4f5a6b7c8d9e0f1a2b3c4d5e6f7a",
                }
            ]
        }
    )

    path: list[list[float]]
    length_m: float
    unconcealed_fraction: float | None = Field(
        description="Share of the path the adversary sees; null without one."
    )
    cost: float
    failure: str | None
    planning_ms: float = Field(description="The search alone, milliseconds.")
    mission_id: str
    costmap_id: str


class IocCreate(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "scene_id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
                    "mode": "traversability",
                    "demonstrations": [[[20.5, 30.5], [30.5, 40.5], [60.5, 60.5]]],
                }
            ]
        }
    )

    scene_id: str
    mode: Literal["traversability", "concealment"]
    demonstrations: list[list[Point]] = Field(
        min_length=1, description="Driven paths, each [[x, y], ...] from its start to its goal."
    )
    adversary: Point | None = Field(None, description="Required for concealment.")


class IocPublic(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "id": "6b7c8d9e0f1a2b3c4d5e6f7a8b9c0d1e",
                    "scene_id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
                    "mode": "traversability",
                    "weights": {"tree_bush": -0.3, "water": -0.8, "road": 0.5},
                    "iterations": 120,
                    "log_likelihood": -412.7,
                    "created_at": "2026-01-01T12:00:00Z",
                }
            ]
        }
    )

    id: str
    scene_id: str
    mode: str
    weights: dict[str, float]
    iterations: int
    log_likelihood: float
    created_at: datetime | None = Field(None, description="When the fit was made (UTC).")
