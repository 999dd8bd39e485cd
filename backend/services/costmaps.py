"""Costmaps: layers from a session's learned weights, an IOC fit or given weights, built and kept.

A costmap row keeps its resolved :class:`Recipe` (the weight vectors, the
context, the adversary and the inflation), so its Nav2 values can always be
rebuilt; the values themselves are cached as ``cache/costmaps/<id>.npy`` under
the data dir and in memory. A new ingredient of a costmap is a field of the
recipe, stored with the row and given to ``build_costmap``, as the keep-out
zones are (the row's ``keepout``): a costmap read back from its cached values
gets its zones again, so that the planner names them and path following sees them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy.orm import Session

from backend.planning import (
    MODES,
    Costmap,
    InflationParams,
    KeepoutZone,
    build_costmap,
    map_server_zip_bytes,
    nav2_bundle_bytes,
    npy_bytes,
    parse_keepout,
    rasterize_zones,
    render_costmap,
    resolve_context,
    weight_vector,
)
from backend.planning.features import feature_names
from backend.services import scenes, sessions
from backend.services.errors import found
from backend.services.runtime import runtime_of
from backend.services.visibility import VisibilityParams, visibility_layers
from backend.store.models import CostmapRow
from backend.store.repositories import CostmapRepository, IocFitRepository
from backend.world import World
from backend.world.render import png_bytes


# ---------------------------------------------------------------------- views
@dataclass(frozen=True)
class ContextView:
    """How much each layer counts in the combined cost."""

    traversability: float
    concealment: float


@dataclass(frozen=True)
class KeepoutZoneView:
    """A keep-out zone: a named polygon the robot must not enter (map metres)."""

    name: str
    polygon: list[list[float]] = field(
        metadata={"doc": "The outline's [x, y] vertices, the first not repeated at the end."}
    )
    holes: list[list[list[float]]] = field(
        metadata={"doc": "Rings inside the outline that are not part of the zone."}
    )

    @classmethod
    def of(cls, zone: KeepoutZone) -> KeepoutZoneView:
        return cls(**zone.to_dict())


@dataclass(frozen=True)
class CostmapView:
    """A costmap's summary and where to download it."""

    id: str
    scene_id: str
    width: int
    height: int
    stats: dict[str, Any]
    context: ContextView
    png: str
    npy: str
    ros_zip: str
    nav2_zip: str = field(
        metadata={"doc": "The Nav2 costmap-filter bundle (keep-out mask, filter parameters)."}
    )
    keepout: list[KeepoutZoneView] = field(
        metadata={"doc": "The keep-out zones whose cells are lethal (none: an empty list)."}
    )

    @classmethod
    def of(cls, row: CostmapRow) -> CostmapView:
        return cls(
            id=row.id,
            scene_id=row.scene_id,
            width=row.width,
            height=row.height,
            stats=row.stats,
            context=ContextView(row.context_traversability, row.context_concealment),
            png=f"/api/costmaps/{row.id}.png",
            npy=f"/api/costmaps/{row.id}.npy",
            ros_zip=f"/api/costmaps/{row.id}/ros.zip",
            nav2_zip=f"/api/costmaps/{row.id}/nav2.zip",
            keepout=[KeepoutZoneView.of(z) for z in parse_keepout(row.keepout or [])],
        )


# ---------------------------------------------------------------------- recipes
@dataclass(frozen=True)
class Recipe:
    """Everything a costmap is built from, resolved to numbers (and stored with its row)."""

    traversability: NDArray[np.float64] | None
    """(G,) reward weights, or None without that layer."""
    concealment: NDArray[np.float64] | None
    context: tuple[float, float]
    adversary: tuple[float, float] | None
    inflation: InflationParams = field(default_factory=InflationParams)
    keepout: tuple[KeepoutZone, ...] = ()
    """Zones the robot must not enter; their cells are lethal."""
    features: Mapping[str, str] = field(default_factory=dict)
    """What each layer's weights are of, by mode: "thesis" (per group, the default for a
    mode left out) or "metres" (per metre of each path-integral feature: a session of the
    metres learner)."""

    def kind(self, mode: str) -> str:
        """The kind of ``mode``'s weights."""
        return self.features.get(mode, "thesis")

    @classmethod
    def of_row(cls, row: CostmapRow) -> Recipe:
        adversary = None
        if row.adversary_x is not None and row.adversary_y is not None:
            adversary = (row.adversary_x, row.adversary_y)
        return cls(
            traversability=_vector(row.traversability_weights),
            concealment=_vector(row.concealment_weights),
            context=(row.context_traversability, row.context_concealment),
            adversary=adversary,
            inflation=InflationParams(**row.inflation),
            keepout=parse_keepout(row.keepout or []),
            features={str(k): str(v) for k, v in (row.features or {}).items()},
        )

    def build(self, db: Session, world: World) -> Costmap:
        """The :class:`backend.planning.Costmap` of this recipe on ``world``."""
        sight = None
        if self.concealment is not None and self.adversary is not None:
            # The Visibility itself: thesis weights read its gamma, metres weights its sight lines.
            sight = visibility_layers(db, world, VisibilityParams(adversary=self.adversary))
        return build_costmap(
            world,
            traversability=self.traversability,
            concealment=self.concealment,
            gamma=sight,
            context=self.context,
            inflation=self.inflation,
            keepout=self.keepout,
            features=dict(self.features),
        )

    def restore(self, world: World, values: NDArray[np.uint8]) -> Costmap:
        """The costmap of this recipe from its cached Nav2 ``values`` (its zones rasterised again)."""
        index = rasterize_zones(self.keepout, world.grid) if self.keepout else None
        return Costmap(
            grid=world.grid,
            values=values,
            context=self.context,
            inflation=self.inflation,
            world=world,
            keepout=self.keepout,
            keepout_index=index,
        )

    def row(self, world: World, *, scene_id: str, spec: Mapping[str, Any]) -> CostmapRow:
        """The row keeping this recipe (its array file is named once the row has its id)."""

        def named(mode: str, w: NDArray[np.float64] | None) -> dict[str, float] | None:
            names = feature_names(world, mode=mode, kind=self.kind(mode))
            return None if w is None else dict(zip(names, w.tolist(), strict=True))

        return CostmapRow(
            scene_id=scene_id,
            spec=_jsonable(dict(spec)),
            traversability_weights=_listed(self.traversability),
            concealment_weights=_listed(self.concealment),
            context_traversability=self.context[0],
            context_concealment=self.context[1],
            adversary_x=None if self.adversary is None else self.adversary[0],
            adversary_y=None if self.adversary is None else self.adversary[1],
            inflation={
                "inscribed_radius": self.inflation.inscribed_radius,
                "inflation_radius": self.inflation.inflation_radius,
                "cost_scaling_factor": self.inflation.cost_scaling_factor,
            },
            keepout=[z.to_dict() for z in self.keepout],
            features=dict(self.features),
            width=world.width,
            height=world.height,
            stats={
                "weights": {
                    "traversability": named("traversability", self.traversability),
                    "concealment": named("concealment", self.concealment),
                },
                "features": {mode: self.kind(mode) for mode in MODES},
            },
            array_file="",
        )


def _vector(values: list[Any] | None) -> NDArray[np.float64] | None:
    return None if values is None else np.asarray(values, np.float64)


def _listed(w: NDArray[np.float64] | None) -> list[float] | None:
    return None if w is None else w.tolist()


def _layer_weights(
    db: Session, world: World, scene_id: str, layer: str, source: Mapping[str, Any]
) -> tuple[NDArray[np.float64], str]:
    """The weights a layer source names (a session, an IOC fit, or explicit weights) and
    what they are of: "thesis" ((G,) per group) or "metres" (a metres learner's session)."""
    if source.get("session_id") is not None:
        sid = str(source["session_id"])
        row, mean, kind = sessions.session_weight_vector(db, sid)
        if row.scene_id != scene_id:
            raise ValueError(
                f"Session '{sid}' was labelled on scene '{row.scene_id}', not on scene "
                f"'{scene_id}'; use a session of this scene."
            )
        if row.mode != layer:
            raise ValueError(
                f"Session '{sid}' learned {row.mode} weights, so it cannot be the {layer} layer; "
                f"use it as the {row.mode} layer."
            )
        return mean, kind
    if source.get("ioc_id") is not None:
        fid = str(source["ioc_id"])
        fit = found(IocFitRepository(db).get(fid), f"There is no IOC fit '{fid}'.")
        if fit.scene_id != scene_id:
            raise ValueError(
                f"IOC fit '{fid}' was made on scene '{fit.scene_id}', not on scene '{scene_id}'."
            )
        if fit.mode != layer:
            raise ValueError(
                f"IOC fit '{fid}' learned {fit.mode} weights, so it cannot be the {layer} layer."
            )
        return np.asarray(fit.weights, np.float64), "thesis"
    return weight_vector(world, dict(source["weights"])), "thesis"


def resolve_recipe(db: Session, world: World, scene_id: str, fields: Mapping[str, Any]) -> Recipe:
    """The recipe of a costmap request (the fields of ``POST /api/costmaps``).

    Raises ``ValueError`` naming the problem: a layer missing while its context
    weight is above 0, a concealment layer without an adversary, an adversary off
    the map, a session or fit of another scene or mode, weights for unknown groups,
    a keep-out zone that is not a simple polygon (``KeepoutError``, naming the zone).
    """
    given = {name: fields.get(name) for name in MODES}
    context = fields.get("context")
    ctx = resolve_context(
        None if context is None else (context["traversability"], context["concealment"]),
        traversability=given["traversability"] is not None,
        concealment=given["concealment"] is not None,
    )
    weights: dict[str, NDArray[np.float64] | None] = {}
    kinds: dict[str, str] = {}
    for name, factor in zip(MODES, ctx, strict=True):
        source = given[name]
        if source is None:
            if factor > 0:
                raise ValueError(
                    f"The {name} context weight is {factor:g} but no {name} layer was given; give "
                    f"one (session_id, ioc_id or weights) or set context.{name} to 0."
                )
            weights[name] = None
        elif factor > 0:
            weights[name], kind = _layer_weights(db, world, scene_id, name, source)
            if kind != "thesis":
                kinds[name] = kind
        else:
            # A layer with context 0 adds nothing to the cost, so it is not built.
            weights[name] = None
    adversary = fields.get("adversary")
    if adversary is not None:
        world.grid.cell_of(adversary, "adversary")
        adversary = (float(adversary[0]), float(adversary[1]))
    elif weights["concealment"] is not None:
        raise ValueError(
            "A concealment layer needs the adversary's position: give adversary [x, y] "
            "(or set context.concealment to 0)."
        )
    inflation = {k: float(v) for k, v in dict(fields.get("inflation") or {}).items()}
    return Recipe(
        traversability=weights["traversability"],
        concealment=weights["concealment"],
        context=ctx,
        adversary=adversary,
        inflation=InflationParams(**inflation),
        keepout=parse_keepout(fields.get("keepout")),
        features=kinds,
    )


# ---------------------------------------------------------------------- use cases
def create_costmap(db: Session, *, scene_id: str, fields: Mapping[str, Any]) -> CostmapRow:
    """Build, store and cache the costmap that ``fields`` describe on scene ``scene_id``."""
    runtime = runtime_of(db)
    world = scenes.get_world(db, scene_id)
    recipe = resolve_recipe(db, world, scene_id, fields)
    costmap = recipe.build(db, world)
    row = recipe.row(world, scene_id=scene_id, spec=fields)
    row.stats = {**costmap.stats(), **row.stats}
    if costmap.keepout_index is not None:
        row.stats["keepout_cells"] = int((costmap.keepout_index >= 0).sum())
    CostmapRepository(db).add(row)
    path = runtime.data.costmap_file(row.id)
    row.array_file = runtime.data.relative(path)
    db.commit()
    runtime.data.write_array(path, np.asarray(costmap.values))
    runtime.costmaps.put(row.id, costmap)
    return row


def build_costmap_view(db: Session, *, scene_id: str, fields: Mapping[str, Any]) -> CostmapView:
    """:func:`create_costmap`'s summary (``POST /api/costmaps``)."""
    return CostmapView.of(create_costmap(db, scene_id=scene_id, fields=fields))


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def get_costmap_row(db: Session, costmap_id: str) -> CostmapRow:
    """The costmap row ``costmap_id``, or :class:`NotFoundError`."""
    return found(CostmapRepository(db).get(costmap_id), f"There is no costmap '{costmap_id}'.")


def describe_costmap(db: Session, costmap_id: str) -> CostmapView:
    return CostmapView.of(get_costmap_row(db, costmap_id))


def load_costmap(db: Session, row: CostmapRow) -> Costmap:
    """The :class:`backend.planning.Costmap` of a row: from memory, its .npy, or rebuilt."""
    runtime = runtime_of(db)
    recipe = Recipe.of_row(row)

    def load() -> Costmap:
        world = scenes.get_world(db, row.scene_id)
        path = runtime.data.path(row.array_file)
        if path.exists():
            try:
                values = np.load(path, allow_pickle=False)
                if values.shape == world.shape and values.dtype == np.uint8:
                    return recipe.restore(world, values)
            except (OSError, ValueError):
                pass  # unreadable: rebuilt below
        costmap = recipe.build(db, world)
        runtime.data.write_array(path, np.asarray(costmap.values))
        return costmap

    return runtime.costmaps.get_or_make(row.id, load)


def costmap_png(db: Session, costmap_id: str) -> bytes:
    """A coloured preview of the costmap as PNG bytes."""
    return png_bytes(render_costmap(load_costmap(db, get_costmap_row(db, costmap_id))))


def costmap_npy(db: Session, costmap_id: str) -> bytes:
    """The (H, W) uint8 Nav2 values as ``.npy`` bytes."""
    return npy_bytes(load_costmap(db, get_costmap_row(db, costmap_id)))


def costmap_ros_zip(db: Session, costmap_id: str) -> bytes:
    """The costmap as a map_server YAML + PGM in a zip."""
    return map_server_zip_bytes(load_costmap(db, get_costmap_row(db, costmap_id)), name="costmap")


def costmap_nav2_zip(db: Session, costmap_id: str) -> bytes:
    """The costmap as a Nav2 costmap-filter bundle (keep-out mask, filter and plugin parameters)."""
    return nav2_bundle_bytes(load_costmap(db, get_costmap_row(db, costmap_id)))
