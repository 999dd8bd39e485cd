"""Costmaps, missions (plans) and IOC fits."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.api.schemas.common import NO_NUL, Metres, Point
from backend.api.schemas.public import public_model
from backend.planning import CONTEXTS, InflationParams, Mode
from backend.planning.keepout import MAX_NAME_LENGTH, MAX_VERTICES, MAX_ZONES
from backend.services.costmaps import ContextView, CostmapView, KeepoutZoneView
from backend.services.ioc import IocFitView
from backend.services.missions import ExecutionView, PlanView


class LayerSource(BaseModel):
    """Where a layer's weights come from: exactly one of a session, a study, an IOC fit or
    explicit weights."""

    session_id: str | None = Field(
        None, description="Use this labelling session's learned weights."
    )
    ioc_id: str | None = Field(None, description="Use the weights of this IOC fit.")
    study_id: str | None = Field(
        None, description="Use this study's pooled weights (every annotator's answers)."
    )
    weights: dict[str, float] | None = Field(
        None,
        description="Reward weight for every group of the scene, none left out "
        "(higher = preferred); a missing or unknown group is a 400 naming it.",
    )

    @model_validator(mode="after")
    def _exactly_one(self) -> LayerSource:
        keys = ("session_id", "study_id", "ioc_id", "weights")
        given = [k for k in keys if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "A layer takes exactly one of session_id, study_id, ioc_id or weights."
            )
        return self


_BALANCE = CONTEXTS["balance"]
_WARTHOG = InflationParams()


class Context(BaseModel):
    """How much each layer counts in the combined cost (default: the balance context)."""

    traversability: float = Field(_BALANCE[0], ge=0, le=1, allow_inf_nan=False)
    concealment: float = Field(_BALANCE[1], ge=0, le=1, allow_inf_nan=False)


class Inflation(BaseModel):
    """Nav2 inflation around lethal cells (defaults: a Clearpath Warthog footprint)."""

    inscribed_radius: Metres = Field(_WARTHOG.inscribed_radius, ge=0, le=100)
    inflation_radius: Metres = Field(_WARTHOG.inflation_radius, ge=0, le=1000)
    cost_scaling_factor: Metres = Field(_WARTHOG.cost_scaling_factor, ge=0, le=1000)

    def params(self) -> InflationParams:
        """The planning core's parameters (``ValueError`` when they do not fit together)."""
        return InflationParams(
            inscribed_radius=self.inscribed_radius,
            inflation_radius=self.inflation_radius,
            cost_scaling_factor=self.cost_scaling_factor,
        )


class KeepoutZone(BaseModel):
    """A polygon the robot must never enter (Nav2's keep-out filter; map metres)."""

    name: str = Field(
        "",
        max_length=MAX_NAME_LENGTH,
        pattern=NO_NUL,
        description="Names the zone in errors and reports (default 'zone N').",
        examples=["nesting birds"],
    )
    polygon: list[Point] = Field(
        min_length=3,
        max_length=MAX_VERTICES,
        description="The outline's [x, y] vertices in order (closing it by repeating the first "
        "is optional). Edges may not cross; a zone may reach off the map.",
        examples=[[[40.0, 40.0], [70.0, 40.0], [60.0, 75.0]]],
    )
    holes: list[list[Point]] = Field(
        default_factory=list,
        max_length=MAX_VERTICES,
        description="Rings inside the outline that are not part of the zone.",
    )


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
    keepout: list[KeepoutZone] | None = Field(
        None,
        max_length=MAX_ZONES,
        description="Keep-out zones: their cells are lethal and inflated like obstacles, so a "
        "plan never enters them; a start or goal inside one is a 400 naming it.",
    )


_COSTMAP_REQUEST: Any = {
    "scene_id": "3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
    "traversability": {"session_id": "9b1c2d3e4f5a6b7c8d9e0f1a2b3c4d5e"},
    "concealment": {
        "weights": {"tree_bush": 1.0, "building_sidewalk_wall_fence": 0.8, "grass": -0.5}
    },
    "adversary": [128.0, 128.0],
    "context": {"traversability": 0.5, "concealment": 0.5},
    "inflation": {"inscribed_radius": 0.69, "inflation_radius": 2.5, "cost_scaling_factor": 3.0},
    "keepout": [{"name": "nesting birds", "polygon": [[40.0, 40.0], [70.0, 40.0], [60.0, 75.0]]}],
}


class CostmapCreate(CostmapFields):
    model_config = ConfigDict(json_schema_extra={"examples": [_COSTMAP_REQUEST]})

    scene_id: str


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
    simulate: bool = Field(
        False,
        description="Also drive the robot's footprint along the path (pure pursuit, the "
        "Warthog's limits) and report it as `execution`.",
    )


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
    mode: Mode
    demonstrations: list[list[Point]] = Field(
        min_length=1, description="Driven paths, each [[x, y], ...] from its start to its goal."
    )
    adversary: Point | None = Field(None, description="Required for concealment.")


_COSTMAP_ID = "2d3e4f5a6b7c8d9e0f1a2b3c4d5e6f7a"
ContextPublic = public_model(ContextView, name="ContextPublic")
KeepoutZonePublic = public_model(KeepoutZoneView, name="KeepoutZonePublic")
ExecutionPublic = public_model(ExecutionView, name="ExecutionPublic")
CostmapPublic = public_model(
    CostmapView,
    name="CostmapPublic",
    examples=[
        CostmapView(
            id=_COSTMAP_ID,
            scene_id="3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
            width=256,
            height=256,
            stats={
                "cells": 65536,
                "free": 41210,
                "graded": 19874,
                "inscribed": 0,
                "lethal": 4452,
                "unknown": 0,
                "mean_graded_cost": 61.2,
                "context": [0.5, 0.5],
                "weights": {
                    "traversability": {"road": 0.6, "grass": 0.2, "water": -0.77},
                    "concealment": {"tree_bush": 1.0, "grass": -0.5},
                },
            },
            context=ContextView(0.5, 0.5),
            png=f"/api/costmaps/{_COSTMAP_ID}.png",
            npy=f"/api/costmaps/{_COSTMAP_ID}.npy",
            ros_zip=f"/api/costmaps/{_COSTMAP_ID}/ros.zip",
            nav2_zip=f"/api/costmaps/{_COSTMAP_ID}/nav2.zip",
            keepout=[
                KeepoutZoneView(
                    "nesting birds", [[40.0, 40.0], [70.0, 40.0], [60.0, 75.0]], holes=[]
                )
            ],
        )
    ],
)
PlanPublic = public_model(
    PlanView,
    name="PlanPublic",
    examples=[
        PlanView(
            path=[[20.5, 30.5], [21.5, 31.5], [220.5, 200.5]],
            length_m=281.4,
            unconcealed_fraction=0.12,
            cost=15234.0,
            failure=None,
            planning_ms=8.1,
            mission_id="4f5a6b7c8d9e0f1a2b3c4d5e6f7a8b9c",
            costmap_id=_COSTMAP_ID,
            execution=ExecutionView(
                completed=True,
                outcome="reached the goal",
                time_s=212.4,
                distance_m=280.9,
                path_length_m=281.4,
                collisions=0,
                keepout_entries=0,
                collided_with=[],
                zones_entered=[],
                first_contact=None,
                first_contact_s=None,
                min_clearance_m=0.82,
                max_cross_track_m=0.31,
                track=[[20.5, 30.5], [21.2, 31.2], [220.5, 200.5]],
            ),
        )
    ],
)
IocPublic = public_model(
    IocFitView,
    name="IocPublic",
    examples=[
        IocFitView(
            id="6b7c8d9e0f1a2b3c4d5e6f7a8b9c0d1e",
            scene_id="3f2a9c0e5b7d4e1f8a6b2c3d4e5f6a7b",
            mode="traversability",
            weights={"tree_bush": -0.3, "water": -0.8, "road": 0.5},
            iterations=120,
            log_likelihood=-412.7,
            created_at=datetime(2026, 1, 1, 12, 0, tzinfo=UTC),
        )
    ],
)
