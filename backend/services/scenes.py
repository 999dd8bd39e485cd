"""Scenes: the worlds the service knows, their files and their map images.

A scene row describes a world; its arrays are one native ``.npz`` file in the
runtime's file store (:mod:`backend.store.blobs`: the database, with a copy in
the data dir), under the name the row keeps, so every server process serves
every scene. A new scene's file is stored before its row is written, and
deleted again if the commit fails, so no committed row lacks its file.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session

from backend.services.errors import NotFoundError, found
from backend.services.runtime import runtime_of
from backend.store.blobs import CachedFileStore
from backend.store.models import SceneRow, SceneSource, as_utc, new_id
from backend.store.repositories import SceneRepository
from backend.world import World
from backend.world.demo import demo_world
from backend.world.formats import load_npz, load_ros_bundle, npz_bytes
from backend.world.osm import BACKGROUND, import_osm, osm_format
from backend.world.render import png_bytes, render_map

log = logging.getLogger(__name__)

UPLOAD_SUFFIXES = (".npz", ".zip")
OSM_RESOLUTION_RANGE = (0.25, 50.0)
"""Metres per cell an OpenStreetMap upload may be rasterised at (checked at the API's edge)."""


# ---------------------------------------------------------------------- views
@dataclass(frozen=True)
class SceneView:
    """A scene's summary."""

    id: str
    name: str
    width: int
    height: int
    resolution: float
    origin: list[float]
    classes: list[str]
    groups: dict[str, list[str]]
    lethal: list[str]
    source: SceneSource = field(metadata={"doc": "'demo' or 'upload'."})
    attribution: str = field(
        metadata={"doc": "Credit owed for the map data; show it with the map."}
    )
    created_at: datetime
    fingerprint: str = field(
        metadata={"doc": "A hash of the scene's arrays and metadata: equal for the same world."}
    )

    @classmethod
    def of(cls, row: SceneRow) -> SceneView:
        return cls(
            id=row.id,
            name=row.name,
            width=row.width,
            height=row.height,
            resolution=row.resolution,
            origin=[row.origin_x, row.origin_y],
            classes=list(row.classes),
            groups={k: list(v) for k, v in row.groups.items()},
            lethal=list(row.lethal),
            source=row.source,  # type: ignore[arg-type]  # written from SceneSource only
            attribution=row.attribution,
            created_at=as_utc(row.created_at),  # type: ignore[arg-type]  # SQLite drops the zone
            fingerprint=row.fingerprint,
        )


# ---------------------------------------------------------------------- reading
def list_scenes(db: Session) -> list[SceneView]:
    """Every scene, oldest first (the demo scene made at the first start comes first)."""
    return [SceneView.of(row) for row in SceneRepository(db).all()]


def get_scene(db: Session, scene_id: str) -> SceneRow:
    """The scene row ``scene_id``, or :class:`NotFoundError`."""
    return found(
        SceneRepository(db).get(scene_id),
        f"There is no scene '{scene_id}'; GET /api/scenes lists them.",
    )


def describe_scene(db: Session, scene_id: str) -> SceneView:
    return SceneView.of(get_scene(db, scene_id))


def get_world(db: Session, scene_id: str) -> World:
    """The world of scene ``scene_id`` (loaded from its file once, then kept in memory)."""
    return world_of(db, get_scene(db, scene_id))


def world_of(db: Session, row: SceneRow) -> World:
    """The world of a scene row (cached per process by scene id and fingerprint)."""
    runtime = runtime_of(db)

    def load() -> World:
        try:
            data = runtime.files.read(row.array_file)
        except FileNotFoundError:
            raise NotFoundError(
                f"The arrays of scene '{row.id}' are stored neither in the database nor in "
                f"the data dir ({row.array_file}); upload the scene again."
            ) from None
        return load_npz(data, name=row.name)

    return runtime.worlds.get_or_make((row.id, row.fingerprint), load)


# ---------------------------------------------------------------------- writing
def add_world(
    db: Session, world: World, *, name: str, source: SceneSource, detail: dict[str, Any]
) -> SceneView:
    """Store ``world`` as a new scene: its file first, then its row (the file goes if that fails)."""
    runtime = runtime_of(db)
    scene_id = new_id()
    array_file = f"scenes/{scene_id}.npz"
    # The file first, in a transaction of its own, before this session writes anything
    # (a SQLite writer holds the only write lock until it commits).
    runtime.files.put(array_file, npz_bytes(world))
    row = SceneRow(
        id=scene_id,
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
        array_file=array_file,
        source=source,
        source_detail=detail,
        attribution=world.attribution,
    )
    try:
        SceneRepository(db).add(row)
        db.commit()
    except Exception:
        db.rollback()
        runtime.files.delete(array_file)
        raise
    runtime.worlds.put((row.id, row.fingerprint), world)
    return SceneView.of(row)


def create_demo_scene(
    db: Session, *, name: str = "", seed: int = 0, size: int = 256, resolution: float = 1.0
) -> SceneView:
    """A new scene holding the built-in demo world of ``size`` x ``size`` cells."""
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
    background: str | None = None,
) -> SceneView:
    """A new scene from an uploaded file at ``path``, its format told by ``filename``.

    A native ``.npz``, a ROS bundle ``.zip``, or an OpenStreetMap extract
    (``.osm.pbf`` / ``.osm``) rasterised at ``resolution`` metres per cell
    (default 1.0) with ``background`` outside every mapped area (default
    ``paved``); only OpenStreetMap uploads take either. Raises ``ValueError``
    (the format's own message, naming ``filename``) when the file is malformed.
    """
    osm = osm_format(filename)
    if osm is not None:
        cell = 1.0 if resolution is None else resolution
        # The upload sits under a temporary name: fmt says what it is, label how to name it.
        stem = Path(filename).name.split(".")[0] or "OpenStreetMap"
        ground = background or BACKGROUND
        world = import_osm(
            path, fmt=osm, label=filename, resolution=cell, name=stem, background=ground
        )
        return add_world(
            db,
            world,
            name=name or stem,
            source="upload",
            detail={
                "filename": filename,
                "format": f"osm-{osm}",
                "resolution": cell,
                "background": ground,
            },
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
    if background is not None:
        raise ValueError(
            f"'{filename}' carries its own classes; 'background' applies only to "
            "OpenStreetMap uploads (.osm.pbf or .osm), so leave it out."
        )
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


def delete_scene(db: Session, scene_id: str) -> None:
    """Delete a scene, everything made on it (sessions, costmaps, missions, fits) and its files."""
    runtime = runtime_of(db)
    row = get_scene(db, scene_id)
    repo = SceneRepository(db)
    caches = [runtime.data.path(f) for f in repo.costmap_files(scene_id)]
    repo.delete(scene_id)
    db.commit()
    runtime.files.delete(row.array_file)
    for f in caches:
        f.unlink(missing_ok=True)
    runtime.worlds.discard_where(lambda key: key[0] == scene_id)


def adopt_data_dir_files(db: Session, files: CachedFileStore | None = None) -> list[str]:
    """Store in the database the scene files only the data dir holds; return their names.

    An install from before scene files lived in the database keeps them only in its
    data dir; its first start (or ``stealthnav db upgrade``) uploads them, so that no
    scene is lost and other processes can serve them too. ``files`` defaults to the
    runtime's (``db``'s).
    """
    names = SceneRepository(db).array_files()
    db.commit()  # the reading transaction ends before the files are written
    adopted = (files or runtime_of(db).files).adopt(names)
    for name in adopted:
        log.info("stored %s from the data dir in the database", name)
    return adopted


def ensure_demo_scene(db: Session) -> SceneView | None:
    """Load the demo world as a scene when there is none; return it, or None if scenes exist."""
    if SceneRepository(db).count() > 0:
        return None
    settings = runtime_of(db).settings
    view = create_demo_scene(db, seed=settings.demo_seed, size=settings.demo_size, name="demo")
    log.info(
        "loaded the demo world (%d x %d, seed %d) as scene %s",
        view.width,
        view.height,
        settings.demo_seed,
        view.id,
    )
    return view


# ---------------------------------------------------------------------- images
def map_png(db: Session, scene_id: str) -> bytes:
    """The scene's terrain in its class colours, shaded by elevation, as PNG bytes."""
    world = get_world(db, scene_id)
    runtime = runtime_of(db)
    path = runtime.data.cache_dir("maps") / f"{world.fingerprint}.png"
    if path.exists():
        return path.read_bytes()
    data = png_bytes(render_map(world))
    runtime.data.write_bytes(path, data)
    return data
