"""The ``stealthnav`` command: the library's work from a shell, and the server.

Each subcommand is a function decorated with :func:`command`; its arguments are
declared in the decorator so that ``stealthnav --help`` lists them all. Long
work shows a progress bar (tqdm) on stderr. A command loads the library modules
it needs when it runs (the imports inside the commands), so that ``--help`` and
the light commands do not wait for the planner, the learning code or the server.
Every command that reads a world reads it with :func:`load_world_arg`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from backend import __version__

# The sight defaults are in the help texts, so the one place that holds them is loaded
# here; every other library module is loaded by the command that needs it, on its call.
from backend.sight.model import SIGHT_DEFAULTS

Handler = Callable[[argparse.Namespace], int | None]
_COMMANDS: list[tuple[str, str, Sequence[tuple[tuple[str, ...], dict[str, Any]]], Handler]] = []


def arg(*flags: str, **kwargs: Any) -> tuple[tuple[str, ...], dict[str, Any]]:
    """One argparse argument of a subcommand."""
    return (flags, kwargs)


def command(
    name: str, help: str, *args: tuple[tuple[str, ...], dict[str, Any]]
) -> Callable[[Handler], Handler]:
    """Register ``fn`` as the subcommand ``name``."""

    def register(fn: Handler) -> Handler:
        _COMMANDS.append((name, help, args, fn))
        return fn

    return register


class CommandError(Exception):
    """A user-facing error: printed as one sentence, exit status 2, no traceback."""


def load_world_arg(
    source: str, *, legend: str | None = None, demo_size: int = 256, demo_seed: int = 0
) -> Any:
    """The world a command names: ``demo`` (the built-in world of ``demo_size`` cells a side,
    seed ``demo_seed``) or a world file (.npz, ROS bundle .zip, or a semantic .png with its
    ``legend``)."""
    # The world modules, loaded by the first command that reads a world.
    from backend.world.demo import demo_world
    from backend.world.formats import load_world

    if source == "demo":
        return demo_world(seed=demo_seed, size=demo_size)
    return load_world(source, legend=legend)


# ---------------------------------------------------------------------- world
@command(
    "demo-world",
    "Write the built-in demo world to a native .npz file.",
    arg("--size", type=int, default=256, help="cells a side (64..2048)"),
    arg("--seed", type=int, default=0),
    arg("--resolution", type=float, default=1.0, help="metres per cell"),
    arg("--out", required=True, help="output .npz path"),
    arg("--png", default=None, help="also render the map to this PNG"),
)
def _demo_world(ns: argparse.Namespace) -> None:
    # Loaded by this command alone (see the module docstring), as in every command below.
    from backend.world.demo import demo_world
    from backend.world.formats import save_npz

    world = demo_world(seed=ns.seed, size=ns.size, resolution=ns.resolution)
    save_npz(world, ns.out)
    print(f"wrote {ns.out}: {world.width} x {world.height} cells, {len(world.classes)} classes")
    if ns.png:
        from backend.world.render import save_map_png  # only with --png

        save_map_png(world, ns.png)
        print(f"wrote {ns.png}")


@command(
    "world-info",
    "Summarise a world file: size, class shares, groups.",
    arg("file", help="a .npz, ROS bundle .zip, or a semantic .png with --legend"),
    arg("--legend", default=None, help="legend JSON for a semantic colour image"),
)
def _world_info(ns: argparse.Namespace) -> None:
    world = load_world_arg(ns.file, legend=ns.legend)
    print(
        f"{world.name or ns.file}: {world.width} x {world.height} cells at {world.resolution:g} m, origin {list(world.origin)}"
    )
    print("class shares:")
    for name, share in sorted(world.class_shares().items(), key=lambda kv: -kv[1]):
        if share > 0:
            print(f"  {name:<12} {100 * share:6.2f}%")
    print("groups:")
    for g, members in world.groups.items():
        print(f"  {g}: {', '.join(members)}")
    print(f"lethal: {', '.join(world.lethal) or '(none)'}")


@command(
    "import-osm",
    "Build a world from an OpenStreetMap extract (.osm.pbf) and, optionally, a DEM.",
    arg("file", help="an .osm.pbf or .osm file"),
    arg("--resolution", type=float, default=1.0, help="metres per cell"),
    arg(
        "--bbox",
        type=float,
        nargs=4,
        metavar=("MIN_LON", "MIN_LAT", "MAX_LON", "MAX_LAT"),
        default=None,
        help="the area to import (default: the whole extract)",
    ),
    arg("--dem", default=None, help="ground heights: GeoTIFF (.tif), .npy or ESRI ASCII (.asc)"),
    arg(
        "--dem-stretch",
        action="store_true",
        help="stretch the DEM over the map instead of placing it by its coordinates",
    ),
    arg("--rules", default=None, help="YAML tag rules in place of the defaults (docs/osm.md)"),
    arg(
        "--background",
        default=None,
        help="the class of cells outside every area a rule covers (default: paved; docs/osm.md)",
    ),
    arg("--out", required=True, help="output .npz path"),
    arg("--png", default=None, help="also render the map to this PNG"),
)
def _import_osm(ns: argparse.Namespace) -> None:
    # Loaded by this command alone (see the module docstring).
    from backend.world.formats import save_npz
    from backend.world.osm import BACKGROUND, DEFAULT_RULES, import_osm

    world = import_osm(
        ns.file,
        resolution=ns.resolution,
        bbox=tuple(ns.bbox) if ns.bbox else None,
        dem=ns.dem,
        dem_stretch=ns.dem_stretch,
        rules=ns.rules or DEFAULT_RULES,
        background=ns.background or BACKGROUND,
    )
    save_npz(world, ns.out)
    shares = sorted(world.class_shares().items(), key=lambda kv: -kv[1])
    top = ", ".join(f"{c} {100 * s:.1f}%" for c, s in shares[:6] if s > 0)
    print(f"wrote {ns.out}: {world.width} x {world.height} cells at {world.resolution:g} m ({top})")
    print(f"map data {world.attribution}")
    if ns.png:
        from backend.world.render import save_map_png  # only with --png

        save_map_png(world, ns.png)
        print(f"wrote {ns.png}")


# ---------------------------------------------------------------------- planning
_COSTMAP_ARGS = (
    arg("world", help="a world file (.npz, ROS bundle .zip)"),
    arg(
        "--trav-weights",
        default=None,
        metavar="G=W,...",
        help="traversability weight per group, e.g. road=1,grass=0.5,water=-1 (every group)",
    ),
    arg("--conc-weights", default=None, metavar="G=W,...", help="concealment weight per group"),
    arg(
        "--adversary",
        type=float,
        nargs=2,
        metavar=("X", "Y"),
        default=None,
        help="adversary position in metres (needed for concealment)",
    ),
    arg(
        "--context",
        nargs="+",
        default=None,
        metavar="A",
        help="traverse | conceal | balance, or two factors A_T A_C (default: the layers given)",
    ),
    arg("--inscribed-radius", type=float, default=None, help="metres (default: Warthog, 0.69)"),
    arg("--inflation-radius", type=float, default=None, help="metres (default 2.5)"),
    arg("--cost-scaling-factor", type=float, default=None, help="per metre (default 3.0)"),
    arg(
        "--keepout",
        default=None,
        metavar="FILE.geojson",
        help="keep-out zones: GeoJSON Polygons in map metres (a 'name' property names each), "
        'or a JSON list of {"name", "polygon"}; their cells are lethal',
    ),
)


def _parse_weights(text: str | None, flag: str) -> dict[str, float] | None:
    if text is None:
        return None
    weights: dict[str, float] = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        try:
            weights[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not name.strip():
            raise CommandError(
                f"{flag} takes GROUP=WEIGHT pairs separated by commas; got '{item}'."
            )
    return weights


def _mission_costmap(ns: argparse.Namespace) -> tuple[Any, Any, Any]:
    """(world, costmap, visibility or None) from the shared costmap options."""
    # The planning and sight cores, loaded by the costmap and plan commands alone.
    from backend.planning import InflationParams, build_costmap, load_keepout
    from backend.sight import visibility

    world = load_world_arg(ns.world)
    zones = () if ns.keepout is None else load_keepout(ns.keepout)
    vis = None
    if ns.adversary is not None:
        vis = visibility(world, ns.adversary)
    context: Any = None
    if ns.context is not None:
        if len(ns.context) == 1:
            context = ns.context[0]
        elif len(ns.context) == 2:
            try:
                context = (float(ns.context[0]), float(ns.context[1]))
            except ValueError:
                raise CommandError(
                    f"--context takes a preset name or two numbers; got {ns.context}."
                ) from None
        else:
            raise CommandError(f"--context takes a preset name or two numbers; got {ns.context}.")
    changes = {
        k: getattr(ns, k)
        for k in ("inscribed_radius", "inflation_radius", "cost_scaling_factor")
        if getattr(ns, k) is not None
    }
    costmap = build_costmap(
        world,
        traversability=_parse_weights(ns.trav_weights, "--trav-weights"),
        concealment=_parse_weights(ns.conc_weights, "--conc-weights"),
        gamma=None if vis is None else vis.gamma,
        context=context,
        inflation=dataclasses.replace(InflationParams(), **changes),
        keepout=zones,
    )
    return world, costmap, vis


@command(
    "costmap",
    "Build a mission costmap from learned weights and write it as PNG, NPY, ROS map_server "
    "files and/or a Nav2 costmap-filter bundle.",
    *_COSTMAP_ARGS,
    arg("--out-png", default=None, help="coloured preview PNG"),
    arg("--out-npy", default=None, help="Nav2 uint8 values as .npy"),
    arg("--out-ros", default=None, help="map_server YAML + PGM into this directory (or a .zip)"),
    arg(
        "--out-nav2",
        default=None,
        metavar="FILE.zip",
        help="Nav2 costmap-filter bundle: keep-out mask (raw), filter and plugin parameters",
    ),
    arg(
        "--ros-mode",
        choices=("scale", "trinary"),
        default="scale",
        help="map_server mode (default scale)",
    ),
)
def _costmap(ns: argparse.Namespace) -> None:
    # Loaded by this command alone (see the module docstring).
    from backend.planning import save_costmap_png, save_map_server, save_nav2_bundle, save_npy

    _, costmap, _ = _mission_costmap(ns)
    stats = costmap.stats()
    print(
        f"costmap {costmap.grid.width} x {costmap.grid.height}, context {stats['context']}: "
        f"{stats['lethal']} lethal, {stats['inscribed']} inscribed, {stats['graded']} graded, "
        f"{stats['free']} free cells"
    )
    _print_zones(costmap)
    if not (ns.out_png or ns.out_npy or ns.out_ros or ns.out_nav2):
        print("(nothing written: give --out-png, --out-npy, --out-ros or --out-nav2)")
    if ns.out_png:
        print(f"wrote {save_costmap_png(costmap, ns.out_png)}")
    if ns.out_npy:
        print(f"wrote {save_npy(costmap, ns.out_npy)}")
    if ns.out_ros:
        print(f"wrote {save_map_server(costmap, ns.out_ros, mode=ns.ros_mode)}")
    if ns.out_nav2:
        print(f"wrote {save_nav2_bundle(costmap, ns.out_nav2)}")


def _print_zones(costmap: Any) -> None:
    """One line per keep-out zone: its name and how many cells it makes lethal."""
    if not costmap.keepout:
        return
    index = costmap.keepout_index
    for k, zone in enumerate(costmap.keepout):
        print(f"keep-out zone '{zone.name}': {int((index == k).sum())} cells")


@command(
    "plan",
    "Plan the optimal path of a mission over its costmap and print the path's metrics.",
    *_COSTMAP_ARGS,
    arg("--start", type=float, nargs=2, metavar=("X", "Y"), required=True, help="metres"),
    arg("--goal", type=float, nargs=2, metavar=("X", "Y"), required=True, help="metres"),
    arg("--out-png", default=None, help="the costmap preview with the path drawn in white"),
    arg(
        "--out-path",
        default=None,
        metavar="FILE",
        help="the path for the robot: .geojson (a LineString), .csv (x,y) or .mcap (a ROS 2 "
        "bag holding one nav_msgs/Path on /plan), map frame, metres",
    ),
    arg(
        "--simulate",
        action="store_true",
        help="drive the robot's footprint along the path (pure pursuit, the Warthog's limits) "
        "and print completion, collisions, keep-out entries, least clearance and time",
    ),
)
def _plan(ns: argparse.Namespace) -> None:
    # Loaded by this command alone (see the module docstring).
    from backend.planning import path_metrics, plan_path, render_costmap, warm_up
    from backend.world.render import png_bytes

    if ns.out_path is not None:
        from backend.robot import path_format  # only with --out-path

        path_format(ns.out_path)  # a name without a known suffix fails before the work
    world, costmap, vis = _mission_costmap(ns)
    _print_zones(costmap)
    warm_up()  # load the compiled search first, so that the time printed is the search's
    path = plan_path(costmap, ns.start, ns.goal)
    metrics = path_metrics(
        world, path.cells, costmap=costmap, visible=None if vis is None else vis.visible
    )
    unconcealed = metrics["unconcealed_fraction"]
    clearance = metrics["min_clearance_m"]
    print(f"path: {len(path.cells)} cells, planned in {path.planning_ms:.1f} ms")
    print(f"  length_m              {metrics['length_m']:.2f}")
    print(f"  cost                  {metrics['cost']:.2f}")
    print(
        f"  unconcealed_fraction  {'n/a (no --adversary)' if unconcealed is None else f'{unconcealed:.3f}'}"
    )
    print(
        f"  min_clearance_m       {'n/a (no obstacles)' if clearance is None else f'{clearance:.2f}'}"
    )
    print(f"  failure               {metrics['failure'] or 'none'}")
    if ns.out_png:
        rgb = render_costmap(costmap).copy()
        rgb[path.cells[:, 0], path.cells[:, 1]] = (255, 255, 255)
        with open(ns.out_png, "wb") as fh:
            fh.write(png_bytes(rgb))
        print(f"wrote {ns.out_png}")
    if ns.out_path:
        from backend.robot import save_path  # only with --out-path

        print(f"wrote {save_path(path, ns.out_path)}")
    if ns.simulate:
        from backend.planning import simulate_execution  # only with --simulate

        _print_execution(simulate_execution(costmap, path))


def _print_execution(report: Any) -> None:
    """The path-following check, one figure a line."""
    clearance = report.min_clearance_m
    print("path following (pure pursuit, Warthog footprint):")
    print(f"  completed             {'yes' if report.completed else 'no'} ({report.outcome})")
    print(f"  time_s                {report.time_s:.1f}")
    print(f"  distance_m            {report.distance_m:.2f}")
    touched = f" ({', '.join(report.collided_with)})" if report.collided_with else ""
    print(f"  collisions            {report.collisions}{touched}")
    entered = f" ({', '.join(report.zones_entered)})" if report.zones_entered else ""
    print(f"  keepout_entries       {report.keepout_entries}{entered}")
    print(
        f"  min_clearance_m       {'n/a (nothing within 3 m)' if clearance is None else f'{clearance:.2f}'}"
    )
    print(f"  max_cross_track_m     {report.max_cross_track_m:.2f}")


# ---------------------------------------------------------------------- robot
@command(
    "import-trajectories",
    "Read a robot's drives (ROS 1 / ROS 2 bags, CSV, GeoJSON) onto a world's grid and write "
    "them as GeoJSON LineStrings (IOC demonstrations, session candidates).",
    arg("files", nargs="+", metavar="FILE",
        help="a .bag, .db3, .mcap, ROS 2 bag folder or .zip of one, .csv (x,y[,t]) or .geojson"),
    arg("--world", required=True, help="a world file (.npz, ROS bundle .zip) or 'demo'"),
    arg("--size", type=int, default=256, help="cells a side of the demo world"),
    arg("--seed", type=int, default=0, help="seed of the demo world"),
    arg("--topic", default=None,
        help="the bag topic to read (default: the only one holding poses)"),
    arg("--offset", type=float, nargs=3, default=None, metavar=("X", "Y", "YAW"),
        help="where the recording's frame sits in the map: metres, metres, radians"),
    arg("--offset-frame", default=None,
        help="the frame --offset applies to (default: any frame that is not the map's)"),
    arg("--map-frame", default="map", help="the name of the world's frame in the recording"),
    arg("--drive-seconds", type=float, default=None, metavar="S",
        help="cut each trajectory into drives of S seconds (the thesis's IOC took 30 s drives)"),
    arg("--out", required=True, metavar="FILE.geojson",
        help="output: a FeatureCollection of LineStrings (cell centres, map metres)"),
)  # fmt: skip
def _import_trajectories(ns: argparse.Namespace) -> None:
    # The robot package (and rosbags, with the first bag), loaded by this command alone.
    import json

    from tqdm import tqdm

    from backend.robot import FrameOffset, read_trajectories, trajectories_geojson

    if not ns.out.lower().endswith((".geojson", ".json")):
        raise CommandError(f"--out {ns.out}: write the trajectories to a .geojson file.")
    world = load_world_arg(ns.world, demo_size=ns.size, demo_seed=ns.seed)
    offset = None
    if ns.offset is not None:
        x, y, yaw = ns.offset
        offset = FrameOffset(x, y, yaw, frame=ns.offset_frame)
    found = []
    bar = tqdm(ns.files, desc="recordings", unit="file", file=sys.stderr, leave=False,
               disable=len(ns.files) < 2)  # fmt: skip
    for name in bar:
        read = read_trajectories(
            name, world.grid, topic=ns.topic, offset=offset, map_frame=ns.map_frame
        )
        if ns.drive_seconds is not None:
            read = [d for t in read for d in t.drives(ns.drive_seconds)]
        for t in read:
            duration = "" if t.duration_s is None else f", {t.duration_s:.1f} s"
            bar.write(
                f"{name}: {t.source}: {len(t.points)} poses, {t.length_m:.1f} m{duration}, "
                f"{len(t.cells)} cells",
                file=sys.stdout,
            )
        found.extend(read)
    bar.close()
    if not found:  # only drives can all be too short: a recording gives a trajectory or fails
        raise CommandError(
            f"No {ns.drive_seconds:g}-second drive crosses two cells of the map; give longer "
            "drives or no --drive-seconds."
        )
    out = Path(ns.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(trajectories_geojson(found)))
    print(f"wrote {out}: {len(found)} trajectories")


# ---------------------------------------------------------------------- service
@command(
    "serve",
    "Serve the REST API, the pages and the 3D viewer (migrates the database first).",
    arg("--host", default=None, help="interface to listen on (default 127.0.0.1)"),
    arg("--port", type=int, default=None, help="HTTP port (default 8000)"),
    arg("--data-dir", default=None, help="runtime data: database, scenes, caches (default data)"),
    arg("--viewer-port", type=int, default=None, help="live 3D viewer port (default 8081)"),
)
def _serve(ns: argparse.Namespace) -> None:
    from backend.app import serve  # the whole server: loaded only to serve

    serve(host=ns.host, port=ns.port, data_dir=ns.data_dir, viewer_port=ns.viewer_port)


@command(
    "db",
    "Database maintenance: 'upgrade' migrates to the newest schema (DATABASE_URL or the data dir's SQLite).",
    arg("action", choices=["upgrade"]),
    arg("--data-dir", default=None, help="where the SQLite file lives (default data)"),
)
def _db(ns: argparse.Namespace) -> None:
    from backend.app import upgrade  # the server's composition, for its database settings

    print(upgrade(data_dir=ns.data_dir))


def _configured(data_dir: str | None) -> Any:
    """The service's settings (environment, ``DATABASE_URL``) with ``--data-dir`` over them."""
    from backend.config import Settings  # the service's settings, for its database and data dir

    return Settings(data_dir=Path(data_dir)) if data_dir else Settings()


@command(
    "dump",
    "Write every table of the database and every file of the data dir to one archive "
    "(a gzipped tar with a manifest of checksums).",
    arg("--out", required=True, help="the archive to write, e.g. stealthnav-2026-01-31.tar.gz"),
    arg("--data-dir", default=None, help="runtime data: database, scenes, caches (default data)"),
)
def _dump(ns: argparse.Namespace) -> None:
    # The store's archive code and the database engine, loaded by these commands alone.
    from backend.store import make_engine
    from backend.store.archive import dump

    settings = _configured(ns.data_dir)
    if not settings.data_dir.is_dir():
        raise CommandError(f"There is no data dir at {settings.data_dir}; check --data-dir.")
    engine = make_engine(settings.resolved_database_url)
    try:
        summary = dump(engine, settings.data_dir, Path(ns.out))
    finally:
        engine.dispose()
    print(f"wrote {ns.out}: {summary.describe()}")


@command(
    "restore",
    "Load an archive of 'stealthnav dump' into an empty database and data dir (checked "
    "against its manifest first; stop the servers of that data first).",
    arg("file", help="an archive written by 'stealthnav dump'"),
    arg("--data-dir", default=None, help="runtime data: database, scenes, caches (default data)"),
    arg(
        "--replace",
        action="store_true",
        help="delete what the database and the data dir hold before restoring",
    ),
)
def _restore(ns: argparse.Namespace) -> None:
    from backend.store import make_engine  # as in dump
    from backend.store.archive import restore

    settings = _configured(ns.data_dir)
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    engine = make_engine(settings.resolved_database_url)
    try:
        summary = restore(Path(ns.file), engine, settings.data_dir, replace=ns.replace)
    finally:
        engine.dispose()
    print(f"restored {ns.file}: {summary.describe()}")


@command(
    "backup",
    "Copy the data dir's SQLite database to a file, safely while servers use it "
    "(sqlite3's online backup; checked after).",
    arg("--out", required=True, help="the copy to write, e.g. backup/stealthnav.db"),
    arg("--data-dir", default=None, help="where the SQLite file lives (default data)"),
)
def _backup(ns: argparse.Namespace) -> None:
    from backend.store.archive import backup_sqlite  # as in dump

    settings = _configured(ns.data_dir)
    counts = backup_sqlite(settings.resolved_database_url, Path(ns.out))
    rows = sum(n for t, n in counts.items() if t != "alembic_version")
    print(f"wrote {ns.out}: {rows} rows in {len(counts)} tables, integrity ok")


# ---------------------------------------------------------------------- viewer
@command(
    "render-query",
    "Write the 3D scene of a pair of candidate trajectories as a viser recording (.viser).",
    arg("--world", required=True, help="a world file (.npz, ROS bundle .zip) or 'demo'"),
    arg("--size", type=int, default=256, help="cells a side of the demo world"),
    arg("--seed", type=int, default=0, help="seed of the demo world and of the candidates"),
    arg("--start", type=float, nargs=2, required=True, metavar=("X", "Y"), help="metres"),
    arg("--goal", type=float, nargs=2, required=True, metavar=("X", "Y"), help="metres"),
    arg(
        "--adversary",
        type=float,
        nargs=2,
        default=None,
        metavar=("X", "Y"),
        help="metres; makes concealment candidates",
    ),
    arg(
        "--candidates",
        type=int,
        default=8,
        help="candidates to choose the most different pair from",
    ),
    arg(
        "--drape-visibility",
        action="store_true",
        help="tint the ground the adversary sees (needs --adversary)",
    ),
    arg("--still", action="store_true", help="no replay of the robots driving"),
    arg("--out", required=True, help="output .viser path; play it with viser's client"),
)
def _render_query(ns: argparse.Namespace) -> None:
    # The 3D viewer (viser) and the sight core, loaded by this command alone.
    from backend.sight import render_visibility
    from viewer.pair import candidate_pair
    from viewer.scene import QueryScene, record_query_scene

    if ns.drape_visibility and ns.adversary is None:
        raise CommandError("--drape-visibility needs --adversary X Y.")
    world = load_world_arg(ns.world, demo_size=ns.size, demo_seed=ns.seed)
    adversary = None if ns.adversary is None else tuple(ns.adversary)
    pair = candidate_pair(
        world, tuple(ns.start), tuple(ns.goal), adversary=adversary, k=ns.candidates, seed=ns.seed
    )
    drape = None
    if ns.drape_visibility:
        if pair.visibility is None:
            raise CommandError("--drape-visibility needs an --adversary whose view to drape.")
        drape = render_visibility(world, pair.visibility)
    query = QueryScene(
        world=world, start=tuple(ns.start), goal=tuple(ns.goal), adversary=adversary,
        a=pair.a, b=pair.b, drape=drape,
    )  # fmt: skip
    data = record_query_scene(query, animate=not ns.still)
    Path(ns.out).write_bytes(data)
    print(
        f"wrote {ns.out}: {len(data) / 1e6:.2f} MB; {pair.mode} pair of {pair.n_candidates} "
        f"candidates, {pair.distance_m:.1f} m apart: A (blue) {len(pair.a)} points, "
        f"B (pink) {len(pair.b)} points"
    )


# ---------------------------------------------------------------------- evaluation
@command(
    "evaluate",
    "Run the thesis's experiments (PbIRL vs IOC, simulated experts) and write the report.",
    arg(
        "--world",
        required=True,
        help="'demo' or a world file (.npz, ROS bundle .zip, .png with --legend)",
    ),
    arg("--legend", default=None, help="legend JSON for a semantic colour image"),
    arg("--out", required=True, help="output directory for report.md, results.json and plots"),
    arg(
        "--quick",
        action="store_true",
        help="a small run (256 m demo world, 2 seeds): a few minutes",
    ),
    arg("--seeds", type=int, default=None, help="simulated experts (default 8, or 2 with --quick)"),
    arg("--missions", type=int, default=None, help="missions per seed"),
    arg(
        "--demo-size",
        type=int,
        default=None,
        help="demo world cells a side (default 1280, 256 with --quick)",
    ),
    arg("--demo-seed", type=int, default=0),
    arg(
        "--annotator",
        choices=("both", "thesis", "person"),
        default="both",
        help="who answers and drives: the thesis's expert, a person-like annotator, or both "
        "(default; each run in its own folder, an overview in report.md)",
    ),
    arg(
        "--learner",
        choices=("auto", "default", "thesis"),
        default="auto",
        help="PbIRL's configuration: the measured defaults, the thesis's (with the length "
        "feature beside it), or (auto) each annotator's own: the thesis's for its expert, the "
        "defaults for the person",
    ),
    arg(
        "--no-path-following",
        action="store_true",
        help="skip driving every plan with the robot's footprint (the path-following table)",
    ),
)
def _evaluate(ns: argparse.Namespace) -> None:
    # Loaded by this command alone (see the module docstring).
    from backend.evaluation import EvaluationConfig, run_evaluation, write_report

    config = EvaluationConfig.quick() if ns.quick else EvaluationConfig()
    if ns.seeds is not None:
        if ns.seeds < 1:
            raise CommandError("--seeds must be at least 1.")
        config = dataclasses.replace(config, seeds=ns.seeds)
    if ns.missions is not None:
        if ns.missions < 1:
            raise CommandError("--missions must be at least 1.")
        config = dataclasses.replace(config, missions=ns.missions)
    if ns.no_path_following:
        config = dataclasses.replace(config, execution=False)
    world = load_world_arg(
        ns.world,
        legend=ns.legend,
        demo_size=ns.demo_size or (256 if ns.quick else 1280),
        demo_seed=ns.demo_seed,
    )
    t0 = time.perf_counter()
    bars: dict[str, Any] = {}
    plain = not sys.stderr.isatty()

    def progress(stage: str, done: int, total: int) -> None:
        # One line per step in a log file; a progress bar per stage on a terminal.
        if plain:
            print(
                f"[{time.perf_counter() - t0:7.1f} s] {stage} {done}/{total}",
                file=sys.stderr,
                flush=True,
            )
            return
        from tqdm import tqdm  # only on a terminal

        bar = bars.get(stage)
        if bar is None:
            bar = bars[stage] = tqdm(total=total, desc=stage, leave=False, file=sys.stderr)
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    annotators = ("thesis", "person") if ns.annotator == "both" else (ns.annotator,)
    learners = {
        who: (ns.learner if ns.learner != "auto" else "thesis" if who == "thesis" else "default")
        for who in annotators
    }
    print(
        f"evaluating on {world.name or ns.world} ({world.width} x {world.height} cells): "
        f"{config.seeds} seeds x {config.missions} missions, annotator "
        f"{' and '.join(annotators)}, learner "
        + ", ".join(f"{learners[w]} ({w})" for w in annotators),
        file=sys.stderr,
    )
    folders = {"thesis": "expert", "person": "person"}
    runs: dict[str, Any] = {}
    minutes = 0.0
    for who in annotators:
        results = run_evaluation(
            world,
            dataclasses.replace(config, annotator=who, learner=learners[who]),
            progress=progress,
        )
        out = Path(ns.out) / folders[who] if len(annotators) > 1 else Path(ns.out)
        written = write_report(results, out, world=world)
        runs[who] = results
        minutes += results["seconds"] / 60
        print(f"wrote {written['report']} and {len(written) - 1} more files")
    if len(annotators) > 1:
        # Loaded by this command alone (see the module docstring).
        from backend.evaluation.report import render_overview

        links = {who: f"{folders[who]}/report.md" for who in annotators}
        overview = Path(ns.out) / "report.md"
        overview.write_text(render_overview(runs, links))
        print(f"wrote {overview}")
    print(f"evaluation done in {minutes:.1f} min")


# ---------------------------------------------------------------------- sight
@command(
    "visibility",
    "What an adversary sees of a world: write the visible region as a PNG (and the layers as .npz).",
    arg("world", help="a .npz, ROS bundle .zip, or a semantic .png with --legend"),
    arg("--legend", default=None, help="legend JSON for a semantic colour image"),
    arg("--adversary", type=float, nargs=2, metavar=("X", "Y"), required=True, help="metres"),
    arg(
        "--eye-height",
        type=float,
        default=SIGHT_DEFAULTS.eye_height,
        help=f"metres above the adversary's surface (default {SIGHT_DEFAULTS.eye_height:g})",
    ),
    arg(
        "--target-height",
        type=float,
        default=SIGHT_DEFAULTS.target_height,
        help=f"metres above each cell's ground (default {SIGHT_DEFAULTS.target_height:g})",
    ),
    arg(
        "--exclusion-radius",
        type=float,
        default=SIGHT_DEFAULTS.exclusion_radius,
        help="metres; nearer concealers do not count "
        f"(default {SIGHT_DEFAULTS.exclusion_radius:g})",
    ),
    arg("--out", required=True, help="output PNG: visible cells tinted over the terrain"),
    arg("--npz", default=None, help="also write visible and gamma (H x W x G) to this .npz"),
)
def _visibility(ns: argparse.Namespace) -> None:
    # Loaded by this command alone (see the module docstring).
    from backend.sight import save_visibility, save_visibility_png, visibility

    world = load_world_arg(ns.world, legend=ns.legend)
    vis = visibility(
        world,
        ns.adversary,
        eye_height=ns.eye_height,
        target_height=ns.target_height,
        exclusion_radius=ns.exclusion_radius,
    )
    print(
        f"visible fraction {vis.visible_fraction:.4f} from [{vis.adversary[0]:g}, {vis.adversary[1]:g}]"
    )
    concealed = vis.gamma.reshape(-1, world.n_groups).mean(axis=0)
    for name, share in zip(world.group_names, concealed, strict=True):
        print(f"  concealed by {name:<30} {100 * share:6.2f}%")
    print(f"wrote {save_visibility_png(world, vis, ns.out)}")
    if ns.npz:
        save_visibility(vis, ns.npz)
        print(f"wrote {ns.npz}")


# ---------------------------------------------------------------------- learning
@command(
    "simulate",
    "Label a session with a simulated expert and print the alignment after each answer.",
    arg("--world", default="demo", help="a world file (.npz, ROS bundle .zip) or 'demo'"),
    arg("--size", type=int, default=256, help="cells a side of the demo world"),
    arg("--mode", choices=("traversability", "concealment"), default="traversability"),
    arg("--queries", type=int, default=30, help="answers to collect"),
    arg("--candidates", type=int, default=40, help="candidate trajectories"),
    arg("--acquisition", default=None,
        help="how pairs are chosen: easy_information, mutual_information, volume_removal, "
             "disagreement, regret, thompson or random (default: the learner's)"),
    arg("--true-weights", default=None,
        help="the expert's weights as GROUP=W,... (default: random, unit norm)"),
    arg("--beta", type=float, default=30.0, help="the expert's rationality"),
    arg("--start", type=float, nargs=2, default=None, metavar=("X", "Y"),
        help="metres (default: free ground near the lower-left corner)"),
    arg("--goal", type=float, nargs=2, default=None, metavar=("X", "Y"),
        help="metres (default: free ground near the upper-right corner)"),
    arg("--adversary", type=float, nargs=2, default=None, metavar=("X", "Y"),
        help="metres (concealment; default the map centre)"),
    arg("--seed", type=int, default=0, help="seeds the demo world, candidates, expert and belief"),
    arg("--annotator", choices=("thesis", "person"), default="thesis",
        help="the thesis's softmax expert on mean shares, or a person-like annotator who judges "
             "each path's cost on their own costmap (see backend/learning/person.py)"),
    arg("--learner", choices=("default", "thesis"), default=None,
        help="the learner's configuration (default: 'default' with --annotator person, else 'thesis')"),
    arg("--features", choices=("thesis", "metres"), default=None,
        help="the learner's features, as POST /api/sessions takes them (default: the learner's)"),
    arg("--user-model", default=None, metavar="JSON",
        help='the belief\'s annotator model settings, as POST /api/sessions takes them, e.g. '
             '\'{"lapse": 0.1, "infer_beta": true}\' (the rest: the learner\'s)'),
    arg("--batch", choices=("greedy", "medoids", "dpp"), default=None,
        help="ask pairs in batches chosen together (a person-like annotator only)"),
    arg("--batch-size", type=int, default=None, help="pairs per batch (default 3)"),
    arg("--k", type=float, default=25.0, help="person: steepness on the relative cost difference"),
    arg("--lapse", type=float, default=0.1, help="person: probability of a random click"),
    arg("--threshold", type=float, default=0.02,
        help="person: relative difference below which paths look equal"),
)  # fmt: skip
def _simulate(ns: argparse.Namespace) -> None:
    # Loaded by this command alone (see the module docstring).
    import numpy as np
    from tqdm import tqdm

    from backend.learning import SimulatedExpert, make_candidates, simulate_session
    from backend.learning.candidates import free_point_near
    from backend.learning.expert import weights_vector

    if ns.queries < 1 or ns.candidates < 2:
        raise CommandError("--queries must be at least 1 and --candidates at least 2.")
    world = load_world_arg(ns.world, demo_size=ns.size, demo_seed=ns.seed)
    x0, x1, y0, y1 = world.grid.extent
    corner = lambda fx, fy: free_point_near(world, [x0 + fx * (x1 - x0), y0 + fy * (y1 - y0)])  # noqa: E731
    start = tuple(ns.start) if ns.start else corner(0.15, 0.15)
    goal = tuple(ns.goal) if ns.goal else corner(0.85, 0.85)
    gamma = None
    if ns.mode == "concealment":
        from backend.sight import visibility  # concealment only

        adversary = tuple(ns.adversary) if ns.adversary else ((x0 + x1) / 2, (y0 + y1) / 2)
        gamma = visibility(world, list(adversary)).gamma
        print(f"adversary at [{adversary[0]:g}, {adversary[1]:g}]")
    names = world.group_names
    if ns.true_weights:
        true = weights_vector(_parse_weights(ns.true_weights, "--true-weights") or {}, names)
    else:
        true = np.random.default_rng([ns.seed, 5]).standard_normal(len(names))
        if ns.mode == "traversability":
            true -= true.mean()  # only differences between groups matter
    norm = float(np.linalg.norm(true))
    if norm == 0:
        raise CommandError("--true-weights are all zero; the expert would have no preference.")
    true = true / norm
    print("true weights: " + ", ".join(f"{g}={w:+.3f}" for g, w in zip(names, true, strict=True)))
    print(f"start [{start[0]:g}, {start[1]:g}], goal [{goal[0]:g}, {goal[1]:g}]")
    learner = ns.learner or (
        "thesis"
        if ns.features == "thesis" or (ns.features is None and ns.annotator == "thesis")
        else "default"
    )
    config = _learner_config(ns, learner)
    if ns.annotator == "person" or config.features != "thesis" or config.batch is not None:
        _simulate_person(ns, world, start, goal, true, learner, config)
        return
    cands = make_candidates(
        world, start, goal, k=ns.candidates, seed=ns.seed, mode=ns.mode, gamma=gamma
    )
    print(f"{len(cands)} candidates in {cands.attempts} attempts. {cands.message}".rstrip())
    if len(cands) < 2:
        raise CommandError("A query needs at least two candidates.")
    expert = SimulatedExpert(true, beta=ns.beta, mode=ns.mode, seed=ns.seed)
    belief = config.belief(len(names), seed=ns.seed, mode=ns.mode)
    bar = tqdm(total=ns.queries, desc="answers", unit="answer", file=sys.stderr, leave=False)

    def report(n: int, answer: Any, b: Any, align: float) -> None:
        bar.update(1)
        bar.write(
            f"{n:3d}  pair ({answer.i:2d}, {answer.j:2d}) -> {answer.choice:<5}  "
            f"alignment {align:.4f}  convergence {b.convergence:.3f}",
            file=sys.stdout,
        )

    record = simulate_session(
        cands.features, expert, queries=ns.queries, acquisition=config.acquisition,
        belief=belief, seed=ns.seed, on_answer=report,
    )  # fmt: skip
    bar.close()
    final = record.belief
    assert final is not None
    print(
        "learned weights: "
        + ", ".join(f"{g}={w:+.3f}" for g, w in zip(names, final.mean, strict=True))
    )
    notes = ["centred (sum zero)" if final.centred else "not centred"]
    if final.uninformed_groups:
        notes.append("uninformed: " + ", ".join(names[k] for k in final.uninformed_groups))
    print(
        f"alignment {record.alignment[-1]:.4f} after {len(record.answers)} answers; "
        + "; ".join(notes)
    )


def _learner_config(ns: argparse.Namespace, learner: str) -> Any:
    """The ``LearnerConfig`` of ``simulate``'s flags: the ``learner`` preset with the options on it
    (the rule of ``POST /api/sessions``)."""
    # Loaded by this command alone (see the module docstring).
    from backend.learning.config import LearnerConfig
    from backend.services.sessions import learner_options

    user_model = None
    if ns.user_model is not None:
        try:
            user_model = json.loads(ns.user_model)
        except json.JSONDecodeError as exc:
            raise CommandError(
                f"--user-model is not JSON ({exc.msg}); give e.g. '{{\"lapse\": 0.1}}'."
            ) from None
    try:
        return learner_options(
            features=ns.features,
            user_model=user_model,
            acquisition=ns.acquisition,
            batch=ns.batch,
            batch_size=ns.batch_size,
            preset=LearnerConfig.default() if learner == "default" else LearnerConfig.thesis(),
        )
    except ValueError as exc:
        raise CommandError(f"the learner's options: {exc}") from None


def _simulate_person(
    ns: argparse.Namespace,
    world: Any,
    start: Any,
    goal: Any,
    true: Any,
    learner: str,
    config: Any,
) -> None:
    """``simulate`` with a person-like annotator, or the new learner: a study session."""
    # Loaded by this command alone (see the module docstring).
    from tqdm import tqdm

    from backend.evaluation.people import (
        SessionSetup,
        person_concealment_weights,
        run_session,
        thesis_person_weights,
    )
    from backend.learning.person import PersonNoise  # the study's pieces, for this command

    if ns.annotator != "person":
        raise CommandError(
            "The new learner (metres features, or batches) is simulated with a person-like "
            "annotator; add --annotator person (or use --learner thesis with the thesis's expert)."
        )
    if ns.candidates > 60:
        raise CommandError("--candidates: a person compares at most 60 candidates here.")
    noise = PersonNoise(steepness=ns.k, lapse=ns.lapse, threshold=ns.threshold)
    sight = None
    if ns.mode == "concealment":
        from backend.sight import visibility  # only concealment needs the sight lines

        x0, x1, y0, y1 = world.grid.extent
        adversary = tuple(ns.adversary) if ns.adversary else ((x0 + x1) / 2, (y0 + y1) / 2)
        sight = visibility(world, list(adversary))
        person_w = person_concealment_weights(world)
    else:
        person_w = thesis_person_weights(world, true)
    setup = SessionSetup(world, tuple(start), tuple(goal), ns.mode, sight, person_w)
    print(
        f"person: k {noise.steepness:g}, lapse {noise.lapse:g}, threshold "
        f"{100 * noise.threshold:g} %; learner: {learner} ({config.features} features, "
        f"{config.acquisition}"
        + (f", {config.batch} batches of {config.batch_size}" if config.batch else "")
        + ")"
    )
    bar = tqdm(total=ns.queries, desc="answers", unit="answer", file=sys.stderr, leave=False)

    def report(n: int, answer: tuple[int, int, str, float], belief: Any) -> None:
        i, j, choice, seconds = answer
        bar.update(1)
        bar.write(
            f"{n:3d}  pair ({i:2d}, {j:2d}) -> {choice:<5} in {seconds:4.1f} s  "
            f"convergence {belief.convergence:.3f}",
            file=sys.stdout,
        )

    checkpoints = sorted({min(20, ns.queries), ns.queries})
    result = run_session(
        setup, config, noise, ns.seed, candidates=ns.candidates, checkpoints=checkpoints,
        on_answer=report,
    )  # fmt: skip
    bar.close()
    summary = result["summary"]
    if summary is None:
        print(
            "Every candidate has the same features for this learner, so no answer could teach "
            "it anything; move the start, goal or adversary, or use metres features."
        )
        return
    names = summary["features"]
    print(
        "learned weights: "
        + ", ".join(f"{g}={w:+.3f}" for g, w in zip(names, result["weights"], strict=True))
    )
    for n, row in result["checkpoints"].items():
        what = (
            f"regret {100 * row['regret']:.2f} %"
            if "regret" in row
            else f"share in sight {row['gap']:+.2f} points"
            if "gap" in row
            else "no plan"
        )
        print(f"after {n} answers: the planned mission's {what} against the person's own plan")
    rat = summary["rationality"]
    notes = [
        f"ambiguous pairs {100 * result['ambiguous']:.1f} %",
        f"rationality {rat['beta']:.1f}" + (" (inferred)" if rat["inferred"] else ""),
    ]
    if result["ordering_at"] is not None:
        notes.append(f"terrain ordering right after {result['ordering_at']} answers")
    if summary["uninformed"]:
        notes.append("uninformed: " + ", ".join(summary["uninformed"]))
    if result["uncovered"]:
        notes.append("no candidate crosses: " + ", ".join(result["uncovered"]))
    print("; ".join(notes))


@command(
    "simulate-study",
    "Run a study with simulated person-like annotators (some careless) through the API and "
    "print the pooled weights, reliabilities, agreement and alignment with the true weights.",
    arg("--url", default=None,
        help="a running server (e.g. http://127.0.0.1:8000); default: the app in this process "
             "over --data-dir"),
    arg("--data-dir", default="data", help="the in-process app's data dir (its database too)"),
    arg("--admin-token", default=None,
        help="the server's admin token (default: STEALTHNAV_ADMIN_TOKEN; in process, its own)"),
    arg("--scene", default=None, help="the scene id (default: the first scene)"),
    arg("--world", default="demo",
        help="with --url: the scene's world file, or 'demo' (of --size and --seed), "
             "for the annotators to judge paths on"),
    arg("--size", type=int, default=256, help="cells a side of the demo world"),
    arg("--annotators", type=int, default=8, help="simulated annotators"),
    arg("--careless", type=int, default=2, help="of them, how many answer at random"),
    arg("--answers", type=int, default=30, help="answers each annotator gives"),
    arg("--candidates", type=int, default=15, help="the study's shared candidates"),
    arg("--repeats", type=int, default=2, help="earlier pairs each session asks again"),
    arg("--conditions", default="mi=mutual_information",
        help="NAME=ACQUISITION,... assigned in balance (e.g. mi=mutual_information,r=random)"),
    arg("--true-weights", default=None,
        help="everyone's true weights as GROUP=W,... (default: random, unit norm)"),
    arg("--start", type=float, nargs=2, default=None, metavar=("X", "Y"),
        help="metres (default: free ground near the lower-left corner)"),
    arg("--goal", type=float, nargs=2, default=None, metavar=("X", "Y"),
        help="metres (default: free ground near the upper-right corner)"),
    arg("--seed", type=int, default=0,
        help="seeds the demo world, the true weights, the study and every annotator"),
)  # fmt: skip
def _simulate_study(ns: argparse.Namespace) -> None:
    # Loaded by this command alone (see the module docstring).
    import numpy as np
    from tqdm import tqdm

    from backend.learning.alignment import unit_weights
    from backend.learning.candidates import free_point_near
    from backend.learning.expert import weights_vector

    if ns.annotators < 1 or not 0 <= ns.careless <= ns.annotators:
        raise CommandError("--annotators must be at least 1 and --careless between 0 and it.")
    if ns.answers < 1 or ns.candidates < 2:
        raise CommandError("--answers must be at least 1 and --candidates at least 2.")
    conditions = []
    for item in filter(None, (t.strip() for t in ns.conditions.split(","))):
        name, _, acquisition = item.partition("=")
        if not name or not acquisition:
            raise CommandError(f"--conditions: '{item}' is not NAME=ACQUISITION.")
        conditions.append({"name": name.strip(), "acquisition": acquisition.strip()})
    with _study_client(ns) as (client, admin, world_of):
        scenes_list = _ok(client.get("/api/scenes"))
        if not scenes_list:
            raise CommandError("The server has no scene; make one first.")
        scene = (
            next((s for s in scenes_list if s["id"] == ns.scene), None)
            if ns.scene
            else (scenes_list[0])
        )
        if scene is None:
            raise CommandError(f"The server has no scene '{ns.scene}'.")
        world = world_of(scene)
        names = world.group_names
        x0, x1, y0, y1 = world.grid.extent
        corner = lambda fx, fy: free_point_near(world, [x0 + fx * (x1 - x0), y0 + fy * (y1 - y0)])  # noqa: E731
        start = list(ns.start) if ns.start else list(corner(0.15, 0.15))
        goal = list(ns.goal) if ns.goal else list(corner(0.85, 0.85))
        if ns.true_weights:
            true = weights_vector(_parse_weights(ns.true_weights, "--true-weights") or {}, names)
        else:
            true = np.random.default_rng([ns.seed, 5]).standard_normal(len(names))
        try:
            true = unit_weights(true, "traversability")
        except ValueError:
            raise CommandError(
                "--true-weights are all equal; the annotators would prefer nothing."
            ) from None
        print("true weights:   " + _weights_line(names, true))
        body = {
            "name": f"simulated study (seed {ns.seed})", "scene_id": scene["id"],
            "mode": "traversability", "start": start, "goal": goal,
            "n_candidates": ns.candidates, "target_answers": ns.answers,
            "repeats": ns.repeats, "conditions": conditions, "seed": ns.seed,
        }  # fmt: skip
        study = _ok(client.post("/api/studies", json=body, headers=admin))
        careful = ns.annotators - ns.careless
        who = [f"careful-{k + 1}" for k in range(careful)]
        who += [f"careless-{k + 1}" for k in range(ns.careless)]
        invitations = _ok(
            client.post(
                f"/api/studies/{study['id']}/invitations", json={"annotators": who}, headers=admin
            )
        )
        print(
            f"study {study['id']}: {study['n_candidates']} candidates, {ns.annotators} annotators "
            f"({ns.careless} careless), {ns.answers} answers each"
        )
        people = [
            SimulatedAnnotator.make(
                world, start, goal, true, inv, careless=k >= careful, seed=ns.seed * 1000 + k
            )  # fmt: skip
            for k, inv in enumerate(invitations)
        ]
        bar = tqdm(total=ns.annotators * ns.answers, desc="answers", unit="answer",
                   file=sys.stderr, leave=False)  # fmt: skip
        left = list(people)
        while left:  # one answer from each in turn, as annotators working side by side would
            for person in list(left):
                if not person.answer_one(client):
                    left.remove(person)
                else:
                    bar.update(1)
        bar.close()
        weights = _ok(client.get(f"/api/studies/{study['id']}/weights", headers=admin))
        agreement = _ok(client.get(f"/api/studies/{study['id']}/agreement", headers=admin))
    from backend.evaluation.people import SessionSetup, thesis_person_weights  # the truth
    from backend.evaluation.study import weights_alignment  # the simulated studies' measure
    from backend.learning.config import LearnerConfig  # the pooled model's learner

    kind = weights["feature_kind"]
    feats = weights["features"]
    setup = SessionSetup(world, (start[0], start[1]), (goal[0], goal[1]), "traversability",
                         None, thesis_person_weights(world, true))  # fmt: skip
    config = LearnerConfig.from_dict(study["conditions"][0]["learner"])
    pooled = np.array([weights["weights"][g] for g in feats])
    print(f"pooled weights ({kind} features): " + _weights_line(feats, pooled))
    if kind == "metres":
        from backend.evaluation.people import expressible_weights  # the costmap's terms

        truth = expressible_weights(np.asarray(setup.true_weights, np.float64))
        print(f"true weights in those terms:   {_weights_line(feats, truth)}")
    print(f"pooled alignment {weights_alignment(setup, config, pooled):.4f} over "
          f"{weights['n_answers']} answers")  # fmt: skip
    print(f"{'annotator':<12} {'condition':<10} {'reliability':>11} {'consistency':>11} "
          f"{'alignment':>9}  (of each one's own posterior mean)")  # fmt: skip
    for name in who:
        a = weights["annotators"].get(name)
        if a is None:
            print(f"{name:<12} (no informative answer)")
            continue
        own = np.array([a["mean"][g] for g in feats])
        c = agreement["consistency"].get(name)
        print(f"{name:<12} {a['condition']:<10} {a['reliability']:>11.3f} "
              f"{'-' if c is None else f'{c:.2f}':>11} "
              f"{weights_alignment(setup, config, own):>9.4f}")  # fmt: skip
    alpha = agreement["krippendorff_alpha"]
    print(
        f"Krippendorff's alpha {'-' if alpha is None else f'{alpha:.3f}'} over "
        f"{agreement['n_units']} pairs answered by two or more"
    )


def _weights_line(names: Sequence[str], w: Any) -> str:
    return ", ".join(f"{g}={v:+.3f}" for g, v in zip(names, w, strict=True))


def _ok(response: Any) -> Any:
    """The JSON of a successful reply, or the server's sentence as a :class:`CommandError`."""
    if response.status_code >= 400:
        try:
            detail = response.json().get("detail")
        except ValueError:
            detail = response.text[:200]
        raise CommandError(f"the server said {response.status_code}: {detail}")
    return response.json()


class _study_client:  # noqa: N801  # used as a context manager, like open()
    """(client, admin headers, world of a scene summary): the in-process app or a server."""

    def __init__(self, ns: argparse.Namespace) -> None:
        self.ns = ns
        self.close: Callable[[], None] = lambda: None

    def __enter__(self) -> tuple[Any, dict[str, str], Callable[[dict[str, Any]], Any]]:
        ns = self.ns
        if ns.url:
            import httpx  # only a running server is asked over the network

            token = ns.admin_token or os.environ.get("STEALTHNAV_ADMIN_TOKEN")
            if not token:
                raise CommandError(
                    "--url needs the server's admin token: --admin-token or STEALTHNAV_ADMIN_TOKEN."
                )
            client = httpx.Client(base_url=ns.url.rstrip("/"), timeout=120.0)
            self.close = client.close
            world = load_world_arg(ns.world, demo_size=ns.size, demo_seed=ns.seed)

            def remote_world(scene: dict[str, Any]) -> Any:
                if scene.get("fingerprint") != world.fingerprint:
                    raise CommandError(
                        f"Scene '{scene['id']}' is not the world of --world {ns.world} (size "
                        f"{ns.size}, seed {ns.seed}); give the scene's own world file or demo "
                        "settings, so that the annotators judge the paths they are shown."
                    )
                return world

            return client, {"Authorization": f"Bearer {token}"}, remote_world
        from fastapi.testclient import TestClient  # the app in this process

        from backend.app import create_app
        from backend.config import Settings
        from backend.services import scenes

        settings = Settings(
            data_dir=Path(ns.data_dir), demo_size=ns.size, demo_seed=ns.seed, log_requests=False
        )
        app = create_app(settings)
        local = TestClient(app)
        local.__enter__()  # starts the app: migrations, the demo scene, the belief workers
        self.close = lambda: local.__exit__(None, None, None)
        runtime = app.state.runtime
        token = ns.admin_token or runtime.admin_token

        def local_world(scene: dict[str, Any]) -> Any:
            with runtime.session_factory() as db:
                return scenes.get_world(db, scene["id"])

        return local, {"Authorization": f"Bearer {token}"}, local_world

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclasses.dataclass
class SimulatedAnnotator:
    """One simulated annotator of ``simulate-study``: a person-like annotator with noise of
    their own, or a careless one clicking A or B at random (the simulated studies' people,
    :mod:`backend.evaluation.study`)."""

    invitation: dict[str, Any]
    person: Any
    grid: Any
    """The world's grid: a shown path's points back to its cells."""
    careless: bool

    @classmethod
    def make(
        cls, world: Any, start: Any, goal: Any, true: Any, invitation: dict[str, Any],
        *, careless: bool, seed: int,
    ) -> SimulatedAnnotator:  # fmt: skip
        # Loaded by simulate-study alone (see the module docstring).
        import numpy as np

        from backend.evaluation.people import SessionSetup, thesis_person_weights
        from backend.evaluation.study import CARELESS, annotator_noise  # the studies' people

        rng = np.random.default_rng([seed, 11])
        noise = CARELESS if careless else annotator_noise(rng)
        setup = SessionSetup(world, tuple(start), tuple(goal), "traversability", None,
                             thesis_person_weights(world, true))  # fmt: skip
        return cls(invitation, setup.person(noise, seed=seed), world.grid, careless)

    def choose(self, query: dict[str, Any]) -> str:
        """This annotator's answer to a query as ``GET /api/sessions/{id}/query`` gives it
        (the two paths' points)."""
        return str(self.person.answer(self._cells(query["a"]), self._cells(query["b"])))

    def answer_one(self, client: Any) -> bool:
        """Answer the session's current pair; False when the session is complete."""
        sid = self.invitation["session_id"]
        r = client.get(f"/api/sessions/{sid}/query")
        if r.status_code == 409:
            return False
        q = _ok(r)
        _ok(client.post(f"/api/sessions/{sid}/answers",
                        json={"query_id": q["query_id"], "choice": self.choose(q)},
                        headers={"X-Session-Token": self.invitation["token"]}))  # fmt: skip
        return True

    def _cells(self, side: dict[str, Any]) -> Any:
        return self.grid.points_to_cells(side["points"])


# ---------------------------------------------------------------------- entry
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="stealthnav", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"stealthnav {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_, args, fn in _COMMANDS:
        p = sub.add_parser(name, help=help_, description=help_)
        for flags, kwargs in args:
            p.add_argument(*flags, **kwargs)
        p.set_defaults(_handler=fn)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    ns = parser.parse_args(argv)
    try:
        rc = ns._handler(ns)
    except (CommandError, ValueError, FileNotFoundError) as exc:
        print(f"stealthnav {ns.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
