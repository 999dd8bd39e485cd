"""Scenes: the worlds the service knows, their files, map images and visibility.

A scene row describes a world; its arrays are one native ``.npz`` file under the
data dir. A new scene's file is written to ``tmp/`` first and moved into place
only after its row has committed, so a failed upload or a crash leaves no row
without a file and no file that matters without a row.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from backend.services.errors import NotFoundError, stored_row
from backend.services.runtime import runtime_of
from backend.store.models import CostmapRow, SceneRow, as_utc
from backend.world import World

log = logging.getLogger(__name__)

UPLOAD_SUFFIXES = (".npz", ".zip")
OSM_RESOLUTION_RANGE = (0.25, 50.0)
"""Metres per cell an OpenStreetMap upload may be rasterised at."""


# ---------------------------------------------------------------------- reading
def scene_summary(row: SceneRow) -> dict[str, Any]:
    """The API's scene summary of a row."""
    return {
        "id": row.id,
        "name": row.name,
        "width": row.width,
        "height": row.height,
        "resolution": row.resolution,
        "origin": [row.origin_x, row.origin_y],
        "classes": list(row.classes),
        "groups": {k: list(v) for k, v in row.groups.items()},
        "lethal": list(row.lethal),
        "source": row.source,
        "attribution": row.attribution,
        "created_at": as_utc(row.created_at),  # SQLite hands it back without its zone
    }


def list_scenes(db: Session) -> list[SceneRow]:
    """Every scene, oldest first (the demo scene made at the first start comes first)."""
    return list(db.scalars(select(SceneRow).order_by(SceneRow.created_at, SceneRow.id)))


def count_scenes(db: Session) -> int:
    return int(db.scalar(select(func.count()).select_from(SceneRow)) or 0)


def get_scene(db: Session, scene_id: str) -> SceneRow:
    """The scene row ``scene_id``, or :class:`NotFoundError`."""
    return stored_row(
        db, SceneRow, scene_id, f"There is no scene '{scene_id}'; GET /api/scenes lists them."
    )


def get_world(db: Session, scene_id: str) -> World:
    """The world of scene ``scene_id`` (loaded from its file once, then kept in memory)."""
    row = get_scene(db, scene_id)
    return world_of(db, row)


def world_of(db: Session, row: SceneRow) -> World:
    """The world of a scene row (cached per process by scene id and fingerprint)."""
    runtime = runtime_of(db)

    def load() -> World:
        from backend.world.formats import load_npz

        path = runtime.data.path(row.array_file)
        if not path.exists():
            raise NotFoundError(
                f"The arrays of scene '{row.id}' are missing from the data dir ({row.array_file}); "
                "upload the scene again."
            )
        return load_npz(path)

    return runtime.worlds.get_or_make((row.id, row.fingerprint), load)


# ---------------------------------------------------------------------- writing
def add_world(
    db: Session, world: World, *, name: str, source: str, detail: dict[str, Any]
) -> SceneRow:
    """Store ``world`` as a new scene: file to tmp, row committed, then the file moved in."""
    from backend.world.formats import save_npz

    runtime = runtime_of(db)
    row = SceneRow(
        name=name or world.name or "scene",
        width=world.width,
        height=world.height,
        resolution=world.resolution,
        origin_x=float(world.origin[0]),
        origin_y=float(world.origin[1]),
        classes=list(world.classes),
        groups={k: list(v) for k, v in world.groups.items()},
        lethal=list(world.lethal),
        fingerprint=world.fingerprint,
        array_file="",
        source=source,
        source_detail=detail,
        attribution=world.attribution,
    )
    db.add(row)
    db.flush()  # assigns the id
    final = runtime.data.scene_file(row.id)
    row.array_file = runtime.data.relative(final)
    with runtime.data.temporary(suffix=".npz") as tmp:
        save_npz(world, tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        try:
            db.commit()
        except Exception:
            db.rollback()
            raise
        try:
            os.replace(tmp, final)
        except OSError:
            # The row is committed but its file could not be placed: take the row back.
            db.delete(row)
            db.commit()
            raise
    runtime.worlds.put((row.id, row.fingerprint), world)
    return row


def create_demo_scene(
    db: Session, *, name: str = "", seed: int = 0, size: int = 256, resolution: float = 1.0
) -> SceneRow:
    """A new scene holding the built-in demo world of ``size`` x ``size`` cells."""
    from backend.world.demo import demo_world

    world = demo_world(seed=seed, size=size, resolution=resolution)
    return add_world(
        db,
        world,
        name=name or f"demo {size} x {size} (seed {seed})",
        source="demo",
        detail={"seed": seed, "size": size, "resolution": resolution},
    )


def import_scene_file(
    db: Session,
    *,
    path: Path,
    filename: str,
    name: str = "",
    resolution: float | None = None,
) -> SceneRow:
    """A new scene from an uploaded file at ``path``, its format told by ``filename``.

    A native ``.npz``, a ROS bundle ``.zip``, or an OpenStreetMap extract
    (``.osm.pbf`` / ``.osm``) rasterised at ``resolution`` metres per cell
    (default 1.0; only OpenStreetMap uploads take one). Raises ``ValueError``
    (the format's own message, naming ``filename``) when the file is malformed.
    """
    from backend.world.osm import osm_format

    osm = osm_format(filename)
    if osm is not None:
        return _import_osm_file(
            db,
            path=path,
            filename=filename,
            name=name,
            fmt=osm,
            resolution=1.0 if resolution is None else resolution,
        )
    suffix = Path(filename).suffix.lower()
    if suffix not in UPLOAD_SUFFIXES:
        raise ValueError(
            f"'{filename}' is neither a native scene (.npz), a ROS bundle (.zip) nor an "
            "OpenStreetMap extract (.osm.pbf or .osm); upload one of those."
        )
    if resolution is not None:
        raise ValueError(
            f"'{filename}' carries its own resolution; 'resolution' applies only to "
            "OpenStreetMap uploads (.osm.pbf or .osm), so leave it out."
        )
    from backend.world.formats import load_npz, load_ros_bundle

    # Read as bytes, so that messages about a malformed file name no temporary path.
    data = path.read_bytes()
    world = load_npz(data) if suffix == ".npz" else load_ros_bundle(data)
    return add_world(
        db,
        world,
        name=name or world.name or Path(filename).stem,
        source="upload",
        detail={"filename": filename},
    )


def _import_osm_file(
    db: Session, *, path: Path, filename: str, name: str, fmt: str, resolution: float
) -> SceneRow:
    """A new scene rasterised from the OpenStreetMap extract at ``path`` (named ``filename``)."""
    low, high = OSM_RESOLUTION_RANGE
    if not low <= resolution <= high:
        raise ValueError(
            f"A resolution of {resolution:g} m per cell is outside {low:g}..{high:g}; "
            "pick one in that range."
        )
    from backend.world.osm import import_osm

    # The upload sits under a temporary name: fmt says what it is, label how to name it.
    stem = Path(filename).name.split(".")[0] or "OpenStreetMap"
    world = import_osm(path, fmt=fmt, label=filename, resolution=resolution, name=stem)
    return add_world(
        db,
        world,
        name=name or stem,
        source="upload",
        detail={"filename": filename, "format": f"osm-{fmt}", "resolution": resolution},
    )


def delete_scene(db: Session, scene_id: str) -> None:
    """Delete a scene, everything made on it (sessions, costmaps, missions, fits) and its files."""
    runtime = runtime_of(db)
    row = get_scene(db, scene_id)
    files = [runtime.data.path(row.array_file)]
    files += [
        runtime.data.path(f)
        for f in db.scalars(select(CostmapRow.array_file).where(CostmapRow.scene_id == scene_id))
    ]
    db.execute(delete(SceneRow).where(SceneRow.id == scene_id))
    db.commit()
    for f in files:
        f.unlink(missing_ok=True)
    runtime.worlds.discard_where(lambda key: isinstance(key, tuple) and key[0] == scene_id)


def ensure_demo_scene(db: Session) -> SceneRow | None:
    """Load the demo world as a scene when there is none; return it, or None if scenes exist."""
    if count_scenes(db) > 0:
        return None
    settings = runtime_of(db).settings
    row = create_demo_scene(db, seed=settings.demo_seed, size=settings.demo_size, name="demo")
    log.info(
        "loaded the demo world (%d x %d, seed %d) as scene %s",
        row.width,
        row.height,
        settings.demo_seed,
        row.id,
    )
    return row


# ---------------------------------------------------------------------- images
def map_png(db: Session, scene_id: str) -> bytes:
    """The scene's terrain in its class colours, shaded by elevation, as PNG bytes."""
    from backend.world.render import png_bytes, render_map

    world = get_world(db, scene_id)
    runtime = runtime_of(db)
    path = runtime.data.cache_dir("maps") / f"{world.fingerprint}.png"
    if path.exists():
        return path.read_bytes()
    data = png_bytes(render_map(world))
    runtime.data.write_bytes(path, data)
    return data


# ---------------------------------------------------------------------- visibility
@dataclass(frozen=True)
class VisibilityParams:
    """Where the adversary is and how the line of sight is measured."""

    adversary: tuple[float, float]
    eye_height: float = 1.5
    target_height: float = 1.0
    exclusion_radius: float = 10.0

    def key(self, world: World) -> str:
        """A file name for the cached arrays of this world and these parameters."""
        text = json.dumps(
            [
                world.fingerprint,
                [round(v, 6) for v in self.adversary],
                round(self.eye_height, 6),
                round(self.target_height, 6),
                round(self.exclusion_radius, 6),
            ]
        )
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def query_string(self) -> str:
        x, y = self.adversary
        return (
            f"x={x:g}&y={y:g}&eye_height={self.eye_height:g}"
            f"&target_height={self.target_height:g}&exclusion_radius={self.exclusion_radius:g}"
        )


def check_point(world: World, point: Sequence[float], what: str) -> tuple[int, int]:
    """The cell of ``point``, or ``ValueError`` naming ``what`` when it is off the map."""
    return world.grid.cell_of(point, what)


def check_passable(world: World, point: Sequence[float], what: str) -> tuple[int, int]:
    """The cell of ``point``; ``ValueError`` naming ``what`` if off the map or in an obstacle."""
    r, c = check_point(world, point, what)
    if world.lethal_mask[r, c]:
        cls = world.classes[int(world.labels[r, c])]
        raise ValueError(
            f"The {what} [{point[0]:g}, {point[1]:g}] is inside an obstacle ({cls}); "
            f"move it onto passable ground."
        )
    return r, c


def visibility_layers(db: Session, world: World, params: VisibilityParams) -> Any:
    """The :class:`backend.sight.Visibility` of ``params`` on ``world``.

    Cached in memory and as a file under the data dir (rebuilt when missing).
    Raises ``ValueError`` when the adversary is off the map.
    """
    check_point(world, params.adversary, "adversary")
    runtime = runtime_of(db)
    key = params.key(world)

    def make() -> Any:
        from backend.sight import Visibility, visibility

        path = runtime.data.visibility_file(key)
        if path.exists():
            try:
                with np.load(path) as f:
                    return Visibility(
                        visible=f["visible"],
                        gamma=f["gamma"],
                        adversary=(float(f["adversary"][0]), float(f["adversary"][1])),
                        eye_height=params.eye_height,
                        target_height=params.target_height,
                        exclusion_radius=params.exclusion_radius,
                        group_names=world.group_names,
                        world_fingerprint=world.fingerprint,
                    )
            except (OSError, KeyError, ValueError):
                log.warning("rebuilding the unreadable visibility cache %s", path.name)
        vis = visibility(
            world,
            list(params.adversary),
            eye_height=params.eye_height,
            target_height=params.target_height,
            exclusion_radius=params.exclusion_radius,
        )
        runtime.data.write_arrays(
            path,
            visible=np.asarray(vis.visible),
            gamma=np.asarray(vis.gamma),
            adversary=np.asarray(vis.adversary, np.float64),
        )
        return vis

    return runtime.visibility.get_or_make(key, make)


def visible_fraction(visible: NDArray[Any]) -> float:
    """Share of the map's cells the adversary sees (expected share for a float map)."""
    return float(np.mean(np.asarray(visible, dtype=np.float64)))


def visibility_png(db: Session, scene_id: str, params: VisibilityParams) -> bytes:
    """The visible cells tinted over the terrain, the adversary marked, as PNG bytes."""
    from backend.sight import render_visibility
    from backend.world.render import png_bytes

    world = get_world(db, scene_id)
    vis = visibility_layers(db, world, params)
    return png_bytes(render_visibility(world, vis))
