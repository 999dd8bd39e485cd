"""The ``stealthnav`` command: the library's work from a shell, and the server.

Each subcommand is a function decorated with :func:`command`; its arguments are
declared in the decorator so that ``stealthnav --help`` lists them all. Long
work shows a progress bar (tqdm) on stderr.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any

Handler = Callable[[argparse.Namespace], int | None]
_COMMANDS: list[tuple[str, str, Sequence[tuple[tuple[str, ...], dict[str, Any]]], Handler]] = []


def arg(*flags: str, **kwargs: Any) -> tuple[tuple[str, ...], dict[str, Any]]:
    """One argparse argument of a subcommand."""
    return (flags, kwargs)


def command(name: str, help: str, *args: tuple[tuple[str, ...], dict[str, Any]]) -> Callable[[Handler], Handler]:
    """Register ``fn`` as the subcommand ``name``."""

    def register(fn: Handler) -> Handler:
        _COMMANDS.append((name, help, args, fn))
        return fn

    return register


class CommandError(Exception):
    """A user-facing error: printed as one sentence, exit status 2, no traceback."""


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
    from backend.world.demo import demo_world
    from backend.world.formats import save_npz

    world = demo_world(seed=ns.seed, size=ns.size, resolution=ns.resolution)
    save_npz(world, ns.out)
    print(f"wrote {ns.out}: {world.width} x {world.height} cells, {len(world.classes)} classes")
    if ns.png:
        from backend.world.render import save_map_png

        save_map_png(world, ns.png)
        print(f"wrote {ns.png}")


@command(
    "world-info",
    "Summarise a world file: size, class shares, groups.",
    arg("file", help="a .npz, ROS bundle .zip, or a semantic .png with --legend"),
    arg("--legend", default=None, help="legend JSON for a semantic colour image"),
)
def _world_info(ns: argparse.Namespace) -> None:
    from backend.world.formats import load_world

    world = load_world(ns.file, legend=ns.legend)
    print(f"{world.name or ns.file}: {world.width} x {world.height} cells at {world.resolution:g} m, origin {list(world.origin)}")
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
    arg("--bbox", type=float, nargs=4, metavar=("MIN_LON", "MIN_LAT", "MAX_LON", "MAX_LAT"), default=None,
        help="the area to import (default: the whole extract)"),
    arg("--dem", default=None, help="ground heights: GeoTIFF (.tif), .npy or ESRI ASCII (.asc)"),
    arg("--dem-stretch", action="store_true", help="stretch the DEM over the map instead of placing it by its coordinates"),
    arg("--rules", default=None, help="YAML tag rules in place of the defaults (docs/osm.md)"),
    arg("--background", default="grass", help="the class of cells no rule covers"),
    arg("--out", required=True, help="output .npz path"),
    arg("--png", default=None, help="also render the map to this PNG"),
)
def _import_osm(ns: argparse.Namespace) -> None:
    from backend.world.formats import save_npz
    from backend.world.osm import DEFAULT_RULES, import_osm

    world = import_osm(
        ns.file,
        resolution=ns.resolution,
        bbox=tuple(ns.bbox) if ns.bbox else None,
        dem=ns.dem,
        dem_stretch=ns.dem_stretch,
        rules=ns.rules or DEFAULT_RULES,
        background=ns.background,
    )
    save_npz(world, ns.out)
    shares = sorted(world.class_shares().items(), key=lambda kv: -kv[1])
    top = ", ".join(f"{c} {100 * s:.1f}%" for c, s in shares[:6] if s > 0)
    print(f"wrote {ns.out}: {world.width} x {world.height} cells at {world.resolution:g} m ({top})")
    print(f"map data {world.attribution}")
    if ns.png:
        from backend.world.render import save_map_png

        save_map_png(world, ns.png)
        print(f"wrote {ns.png}")


# ---------------------------------------------------------------------- entry
def build_parser() -> argparse.ArgumentParser:
    from backend import __version__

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
