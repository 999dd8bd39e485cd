"""Build a :class:`World` from an OpenStreetMap extract (``.osm.pbf`` / ``.osm``) and a DEM.

OpenStreetMap features are rasterised into Stealthnav's terrain classes by
:class:`TagRule` s: each rule matches tags, names a class, says whether it
applies to areas, lines or points, and how wide a line or point is. Rules are
painted in order of priority (higher paints over lower), so a bridge paints
over the river under it and a building over the park around it. The default
rules (:data:`DEFAULT_RULES`) follow the table in ``docs/osm.md``; any set can
be given instead (a list of rules, or a YAML file, see :func:`load_rules`).

Coordinates are projected to a local metric frame around the area's centre
(equirectangular: exact enough for the few kilometres an extract spans; the
error at 5 km from the centre is below 0.1 %). The grid's origin is the
projected lower-left corner of the bounding box.

OpenStreetMap data is © OpenStreetMap contributors, under the ODbL: every
world built here carries that attribution, and every picture of it shows it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image, ImageDraw
from scipy import ndimage

from backend.world.classes import DEFAULT_CLASSES, DEFAULT_GROUPS, DEFAULT_LETHAL, present_groups
from backend.world.grid import Grid
from backend.world.model import World
from backend.world.osm_edges import EdgeWays

OSM_ATTRIBUTION = "© OpenStreetMap contributors"
EARTH_RADIUS_M = 6_371_008.8
MAX_CELLS_A_SIDE = 8192

Geometry = Literal["area", "line", "point"]

# Object heights (metres) when the tags say nothing: what a sensor would see.
DEFAULT_HEIGHTS: dict[str, float] = {
    "tree": 8.0,
    "bush": 1.5,
    "building": 9.0,
    "wall": 2.5,
    "fence": 1.5,
    "pole": 6.0,
    "tower": 20.0,
    "billboard": 4.0,
    "bench": 0.8,
    "stones": 0.5,
    "rock": 1.0,
    "vehicle": 1.6,
    "factory": 12.0,
}
METRES_PER_LEVEL = 3.0


@dataclass(frozen=True)
class TagRule:
    """OSM objects of ``geometry`` whose tags all match ``tags`` become class ``cls``.

    ``tags`` maps a key to the accepted values, or to ``None`` for any value.
    ``unless`` maps a key to values that rule the object out (``None``: any
    value of that key does), e.g. a railway in a tunnel is not on the ground.
    ``width`` is a line's width or a point's diameter in metres (a ``width``
    tag on the object wins for lines). ``height`` overrides the class's default
    object height.
    """

    tags: Mapping[str, tuple[str, ...] | None]
    cls: str
    geometry: Geometry
    priority: int = 0
    width: float = 0.0
    height: float | None = None
    unless: Mapping[str, tuple[str, ...] | None] = field(default_factory=dict)

    def matches(self, tags: Mapping[str, str]) -> bool:
        for key, values in self.tags.items():
            value = tags.get(key)
            if value is None or (values is not None and value not in values):
                return False
        for key, values in self.unless.items():
            value = tags.get(key)
            if value is not None and (values is None or value in values):
                return False
        return True


def _rule(spec: str, cls: str, geometry: Geometry, priority: int, width: float = 0.0) -> TagRule:
    """``"key=a|b,key2,key3!=c|d,!key4"`` -> a rule.

    ``key`` alone: any value; ``key!=c|d``: not when the object's ``key`` is
    ``c`` or ``d``; ``!key``: not when the object has ``key`` at all.
    """
    tags: dict[str, tuple[str, ...] | None] = {}
    unless: dict[str, tuple[str, ...] | None] = {}
    for part in spec.split(","):
        part = part.strip()
        if part.startswith("!"):
            unless[part[1:].strip()] = None
            continue
        key, sep, values = part.partition("!=") if "!=" in part else part.partition("=")
        parsed = tuple(v.strip() for v in values.split("|")) if values else None
        (unless if sep == "!=" else tags)[key.strip()] = parsed
    if not tags:
        raise ValueError(f"The tags '{spec}' accept nothing: give at least one key=value or key.")
    return TagRule(
        tags=tags, cls=cls, geometry=geometry, priority=priority, width=width, unless=unless
    )


# Ways under the ground: in a tunnel, underground, or on a level below it. (A way
# through a building's passage or under a roof is on the ground, and drawn.)
UNDERGROUND = "tunnel!=yes|culvert|flooded,location!=underground,layer!=-1|-2|-3|-4|-5"
# Tracks on the ground (not abandoned or razed: nothing is left of those).
RAILWAYS = "railway=rail|light_rail|subway|narrow_gauge|monorail|funicular|preserved|disused"

# What the unbuilt ground of a land use is: town land is paved (yards, courtyards,
# forecourts), work land gravel or bare ground, green land use grass.
PAVED_LANDUSE = (
    "residential|commercial|retail|civic|civil|institutional|education|religious|garages"
)
GRAVEL_LANDUSE = (
    "industrial|construction|brownfield|railway|port|depot|quarry|landfill|farmyard|military"
)
GREEN_LANDUSE = "cemetery|allotments|orchard|farmland|flowerbed|plant_nursery|vineyard|greenfield"
# The grounds of schools, hospitals, churches and offices of state: yards, paved.
PAVED_GROUNDS = (
    "school|university|college|kindergarten|hospital|clinic|place_of_worship|townhall|"
    "courthouse|library|theatre|fire_station|police|marketplace"
)

# Lowest priority first. The table in docs/osm.md lists the same rules.
DEFAULT_RULES: tuple[TagRule, ...] = (
    # Land use (priorities 1-9): the ground of a block, under every real object.
    _rule("place=city_block|plot", "paved", "area", 1),
    _rule(f"landuse={PAVED_LANDUSE}", "paved", "area", 2),
    _rule(f"landuse={GRAVEL_LANDUSE}", "gravel", "area", 2),
    _rule(f"landuse={GREEN_LANDUSE}", "grass", "area", 2),
    _rule(f"amenity={PAVED_GROUNDS}", "paved", "area", 3),
    _rule("landuse=grass|meadow|village_green|recreation_ground", "grass", "area", 10),
    _rule("leisure=park|pitch|garden|playground|common", "grass", "area", 10),
    _rule("natural=grassland|heath", "grass", "area", 10),
    _rule("landuse=forest", "tree", "area", 20),
    _rule("natural=wood", "tree", "area", 20),
    _rule("natural=scrub", "bush", "area", 25),
    _rule("natural=sand|beach", "yellow sand", "area", 30),
    _rule("natural=shingle", "gray sand", "area", 30),
    _rule("natural=bare_rock|scree|stone", "rock", "area", 30),
    _rule("natural=water", "water", "area", 40),
    _rule("landuse=basin|reservoir|pond", "water", "area", 40),
    _rule("waterway=riverbank", "water", "area", 40),
    _rule("waterway=river", "water", "line", 42, 15.0),
    _rule("waterway=canal", "water", "line", 42, 8.0),
    _rule("waterway=stream", "water", "line", 42, 3.0),
    _rule("waterway=ditch|drain", "water", "line", 42, 1.5),
    _rule("amenity=parking", "road", "area", 45),
    _rule(f"highway=pedestrian|footway,{UNDERGROUND}", "sidewalk", "area", 50),
    _rule("place=square", "sidewalk", "area", 50),
    _rule(f"railway=platform,{UNDERGROUND}", "sidewalk", "area", 50),
    _rule(f"highway=platform,{UNDERGROUND}", "sidewalk", "area", 50),
    # Crowns (6 m across) under the ways: a street tree, alone or in a row, stands
    # beside the carriageway or path and is pruned clear of it (some 4.5 m over a
    # street, 2.5 m over a path), so a robot on the way, and a line of sight at eye
    # height (1.5 m) along or across it, pass under the crown. Drawn over the way, a
    # crown was an 8 m column of tree standing in the street. It stays over the lawn,
    # yard or plaza the tree stands in.
    _rule("natural=tree", "tree", "point", 54, 6.0),
    _rule("natural=tree_row", "tree", "line", 54, 6.0),
    _rule(f"highway=motorway|trunk,{UNDERGROUND}", "road", "line", 55, 14.0),
    _rule(f"highway=primary,{UNDERGROUND}", "road", "line", 55, 10.0),
    _rule(f"highway=secondary,{UNDERGROUND}", "road", "line", 55, 8.0),
    _rule(f"highway=tertiary,{UNDERGROUND}", "road", "line", 55, 7.0),
    _rule(f"highway=residential|unclassified|living_street,{UNDERGROUND}", "road", "line", 55, 6.0),
    _rule(f"highway=service,{UNDERGROUND}", "road", "line", 55, 4.0),
    _rule(
        f"highway=footway|path|cycleway|pedestrian|steps|track|bridleway,{UNDERGROUND}",
        "sidewalk",
        "line",
        56,
        2.5,
    ),
    _rule(f"footway=sidewalk,{UNDERGROUND}", "sidewalk", "line", 57, 2.5),
    # Tracks lie in the street they run along: over its road, under its bridges.
    _rule(f"{RAILWAYS},{UNDERGROUND}", "rail", "line", 60, 4.0),
    _rule(f"railway=tram,{UNDERGROUND}", "rail", "line", 60, 2.5),
    _rule("highway,bridge=yes|viaduct", "bridge", "line", 65, 6.0),
    _rule("man_made=bridge|pier", "bridge", "area", 65),
    # A railway bridge is tracks: rail over whatever it crosses.
    _rule(f"{RAILWAYS},bridge=yes|viaduct", "rail", "line", 66, 4.0),
    _rule("railway=tram,bridge=yes|viaduct", "rail", "line", 66, 2.5),
    _rule("natural=stone", "stones", "point", 70, 2.0),
    _rule("barrier=hedge", "bush", "line", 80, 1.5),
    _rule("barrier=fence", "fence", "line", 80, 0.5),
    _rule("barrier=wall|retaining_wall|city_wall", "wall", "line", 80, 0.6),
    _rule("amenity=bench", "bench", "point", 85, 1.5),
    _rule("man_made=flagpole|mast|utility_pole", "pole", "point", 85, 0.5),
    _rule("highway=street_lamp", "pole", "point", 85, 0.5),
    _rule("advertising=billboard", "billboard", "point", 85, 3.0),
    _rule("building", "building", "area", 100),
    _rule("man_made=tower", "tower", "area", 100),
    _rule("man_made=tower", "tower", "point", 100, 6.0),
)
BACKGROUND = "paved"
"""The class of a cell outside every area a rule covers: in a town's extract,
ground no one mapped is most likely paved (a yard, a strip beside a street);
``background=`` (``--background``) says otherwise, e.g. ``grass`` in the country."""


def load_rules(path: str | Path) -> tuple[TagRule, ...]:
    """Read tag rules from YAML: a list of ``{tags: "key=a|b", class: ..., geometry: ..., priority, width, height}``."""
    try:
        raw = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"Cannot read the tag rules in {path}: {exc}") from exc
    if not isinstance(raw, list) or not raw:
        raise ValueError(f"The tag rules in {path} must be a non-empty YAML list of rules.")
    rules = []
    for i, item in enumerate(raw):
        try:
            rule = _rule(
                str(item["tags"]),
                str(item["class"]),
                item["geometry"],
                int(item.get("priority", 0)),
                float(item.get("width", 0.0)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(
                f"Tag rule {i + 1} in {path} needs 'tags', 'class' and 'geometry' ({exc})."
            ) from exc
        if rule.geometry not in ("area", "line", "point"):
            raise ValueError(
                f"Tag rule {i + 1} in {path}: geometry must be area, line or point, not {rule.geometry!r}."
            )
        if "height" in item:
            rule = replace(rule, height=float(item["height"]))
        rules.append(rule)
    return tuple(rules)


@dataclass(frozen=True)
class LocalProjection:
    """Equirectangular projection around (lon0, lat0): metres east (x) and north (y)."""

    lon0: float
    lat0: float

    def forward(
        self, lon: NDArray[np.float64], lat: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        k = math.pi / 180.0 * EARTH_RADIUS_M
        return (lon - self.lon0) * k * math.cos(math.radians(self.lat0)), (lat - self.lat0) * k

    def inverse(
        self, x: NDArray[np.float64], y: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        k = math.pi / 180.0 * EARTH_RADIUS_M
        return self.lon0 + x / (k * math.cos(math.radians(self.lat0))), self.lat0 + y / k


@dataclass
class _Shape:
    priority: int
    order: int
    cls: str
    geometry: Geometry
    rings: list[NDArray[np.float64]]  # lon/lat (N, 2); area: outer ring first, then its holes
    width: float
    height: float
    holes: int = 0


@dataclass
class OsmExtract:
    """What was read from the file: the matched shapes and the data's lon/lat bounds."""

    shapes: list[_Shape] = field(default_factory=list)
    bounds: tuple[float, float, float, float] | None = None  # min lon, min lat, max lon, max lat


def _parse_metres(value: str | None) -> float | None:
    """'12', '12 m', '12.5m', '40 ft' -> metres; None when unreadable."""
    if not value:
        return None
    m = re.match(r"^\s*([0-9]+(?:[.,][0-9]+)?)\s*(m|ft|')?\s*$", value)
    if not m:
        return None
    number = float(m.group(1).replace(",", "."))
    return number * 0.3048 if m.group(2) in ("ft", "'") else number


def _object_height(rule: TagRule, tags: Mapping[str, str]) -> float:
    if rule.height is not None:
        return rule.height
    h = _parse_metres(tags.get("height"))
    if h is None and rule.cls == "building":
        levels = _parse_metres(tags.get("building:levels"))
        if levels is not None:
            h = levels * METRES_PER_LEVEL + 1.0
    if h is None:
        h = DEFAULT_HEIGHTS.get(rule.cls, 0.0)
    return float(min(max(h, 0.0), 500.0))


def _best_rule(
    rules: Sequence[TagRule], geometry: Geometry, tags: Mapping[str, str]
) -> TagRule | None:
    best = None
    for rule in rules:
        if (
            rule.geometry == geometry
            and rule.matches(tags)
            and (best is None or rule.priority > best.priority)
        ):
            best = rule
    return best


def osm_format(filename: str) -> str | None:
    """'pbf' or 'osm' (XML) from a file name, None when it names neither."""
    name = filename.lower()
    if name.endswith(".pbf"):
        return "pbf"
    if name.endswith((".osm", ".osm.xml")):
        return "osm"
    return None


def read_osm(
    path: str | Path,
    rules: Sequence[TagRule] = DEFAULT_RULES,
    *,
    fmt: str | None = None,
    label: str | None = None,
) -> OsmExtract:
    """Read every object of an ``.osm.pbf`` / ``.osm`` file that one of ``rules`` matches.

    ``fmt`` ("pbf" or "osm") overrides the format the file name implies (for uploads
    kept under a temporary name); ``label`` is the file's name in messages.
    """
    # pyosmium's C++ reader is loaded by the import itself, not by every user of the world.
    import osmium

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"No OpenStreetMap file at {path}.")
    fmt = fmt or osm_format(path.name) or "pbf"
    label = label or path.name
    extract = OsmExtract()
    lon_min = lat_min = math.inf
    lon_max = lat_max = -math.inf
    order = 0
    try:
        file = osmium.io.File(str(path), fmt)
        area_rules = [r for r in rules if r.geometry == "area"]
        edges = EdgeWays.prepare(osmium, file, lambda t: any(r.matches(t) for r in area_rules))
        processor = osmium.FileProcessor(file).with_areas().with_locations()
        obj: Any  # pyosmium yields nodes, ways, relations and areas; each branch asks which
        for obj in processor:
            tags = {t.k: t.v for t in obj.tags}
            if obj.is_node():
                loc = obj.location
                if not loc.valid():
                    continue
                lon_min, lon_max = min(lon_min, loc.lon), max(lon_max, loc.lon)
                lat_min, lat_max = min(lat_min, loc.lat), max(lat_max, loc.lat)
                if not tags:
                    continue
                rule = _best_rule(rules, "point", tags)
                if rule is None:
                    continue
                ring = np.array([[loc.lon, loc.lat]])
                extract.shapes.append(
                    _Shape(
                        rule.priority,
                        order,
                        rule.cls,
                        "point",
                        [ring],
                        rule.width,
                        _object_height(rule, tags),
                    )
                )
            elif obj.is_way():
                edges.see_way(obj, tags)
                if not tags:
                    continue
                rule = _best_rule(rules, "line", tags)
                if rule is None:
                    continue
                ring = np.array([[n.lon, n.lat] for n in obj.nodes if n.location.valid()])
                if len(ring) < 2:
                    continue
                width = _parse_metres(tags.get("width")) or rule.width
                extract.shapes.append(
                    _Shape(
                        rule.priority,
                        order,
                        rule.cls,
                        "line",
                        [ring],
                        width,
                        _object_height(rule, tags),
                    )
                )
            elif obj.is_area():
                edges.see_area(obj)
                rule = _best_rule(rules, "area", tags)
                if rule is None:
                    continue
                height = _object_height(rule, tags)
                for outer in obj.outer_rings():
                    rings = [np.array([[n.lon, n.lat] for n in outer])]
                    holes = [
                        np.array([[n.lon, n.lat] for n in inner])
                        for inner in obj.inner_rings(outer)
                    ]
                    rings.extend(holes)
                    extract.shapes.append(
                        _Shape(
                            rule.priority, order, rule.cls, "area", rings, 0.0, height, len(holes)
                        )
                    )
            order += 1
    except RuntimeError as exc:  # osmium reports unreadable files as RuntimeError
        raise ValueError(f"{label} is not a readable OpenStreetMap file ({fmt}): {exc}") from exc
    if lon_min == math.inf:
        raise ValueError(f"{label} holds no located nodes: is it an OpenStreetMap extract?")
    extract.bounds = (lon_min, lat_min, lon_max, lat_max)
    extract.shapes.extend(_edge_shapes(edges, rules, edges.box(extract.bounds), order))
    return extract


def _edge_shapes(
    edges: EdgeWays, rules: Sequence[TagRule], box: tuple[float, float, float, float], order: int
) -> list[_Shape]:
    """Shapes of the areas the extract's edge cut, and of the sea its coastline bounds.

    The sea takes the class of the rule for ``natural=water`` areas, one priority
    below it (so anything on the water paints over it); no such rule, no sea.
    """
    shapes = []
    for area in edges.cut_areas(box):
        rule = _best_rule(rules, "area", area.tags)
        assert rule is not None  # only areas a rule matches are kept
        height = _object_height(rule, area.tags)
        shapes.append(
            _Shape(rule.priority, order, rule.cls, "area", area.rings, 0.0, height, area.holes)
        )
        order += 1
    water = _best_rule(rules, "area", {"natural": "water"})
    if water is not None:
        for rings in edges.sea(box):
            shapes.append(
                _Shape(
                    water.priority - 1, order, water.cls, "area", rings, 0.0, 0.0, len(rings) - 1
                )
            )
            order += 1
    return shapes


def _band(
    draw_l: ImageDraw.ImageDraw,
    draw_h: ImageDraw.ImageDraw,
    pts: list[tuple[float, float]],
    width: float,
    value: int,
    height: float,
) -> None:
    """A line as one rectangle a segment and a disc a vertex, ``width`` cells across.

    Pillow's own lines two pixels wide stray up to a cell to one side of where
    the line lies (a sixth of the cells under a tram track's centre were left
    out). Pillow fills every pixel such a shape touches, so a band half a cell
    narrower than the line covers about as many cells as the line would, and
    every cell it passes through.
    """
    p = np.asarray(pts, np.float64)
    r = width / 2
    d = np.diff(p, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    keep = length > 0
    normal = np.stack([-d[keep, 1], d[keep, 0]], 1) * (r / length[keep, None])
    for a, b, n in zip(p[:-1][keep], p[1:][keep], normal, strict=True):
        corners = [tuple(a + n), tuple(b + n), tuple(b - n), tuple(a - n)]
        draw_l.polygon(corners, fill=value)
        draw_h.polygon(corners, fill=height)
    for u, v in p:
        box = (u - r, v - r, u + r, v + r)
        draw_l.ellipse(box, fill=value)
        draw_h.ellipse(box, fill=height)


def rasterise(
    extract: OsmExtract,
    *,
    bbox: tuple[float, float, float, float] | None = None,
    resolution: float = 1.0,
    classes: Sequence[str] = DEFAULT_CLASSES,
    background: str = BACKGROUND,
) -> tuple[NDArray[np.uint8], NDArray[np.float32], LocalProjection, Grid]:
    """Paint the extract's shapes into (labels, object heights) over ``bbox`` (lon/lat)."""
    if bbox is None:
        assert extract.bounds is not None
        bbox = extract.bounds
    lon_min, lat_min, lon_max, lat_max = bbox
    if not (lon_min < lon_max and lat_min < lat_max):
        raise ValueError(
            f"The bounding box {bbox} is empty: give min lon, min lat, max lon, max lat."
        )
    if not (-180 <= lon_min and lon_max <= 180 and -85 <= lat_min and lat_max <= 85):
        raise ValueError(f"The bounding box {bbox} is not in degrees of longitude and latitude.")
    if not resolution > 0:
        raise ValueError(
            f"The resolution must be a positive number of metres per cell; got {resolution}."
        )
    proj = LocalProjection((lon_min + lon_max) / 2, (lat_min + lat_max) / 2)
    (x0, x1), (y0, y1) = proj.forward(np.array([lon_min, lon_max]), np.array([lat_min, lat_max]))
    width = int(math.ceil((x1 - x0) / resolution))
    height = int(math.ceil((y1 - y0) / resolution))
    if max(width, height) > MAX_CELLS_A_SIDE:
        raise ValueError(
            f"The area is {width} x {height} cells at {resolution:g} m; at most {MAX_CELLS_A_SIDE} a side: "
            "choose a coarser resolution or a smaller bounding box."
        )
    grid = Grid(height, width, resolution, (float(x0), float(y0)))
    index = {c: i for i, c in enumerate(classes)}
    for shape in extract.shapes:
        if shape.cls not in index:
            raise ValueError(
                f"A tag rule names class '{shape.cls}', which is not one of the classes {list(classes)}."
            )
    if background not in index:
        raise ValueError(
            f"The background class '{background}' is not one of the classes; "
            f"give one of {', '.join(classes)}."
        )

    labels = Image.new("L", (width, height), index[background])
    heights = Image.new("F", (width, height), 0.0)
    draw_l, draw_h = ImageDraw.Draw(labels), ImageDraw.Draw(heights)

    def pixels(ring: NDArray[np.float64]) -> list[tuple[float, float]]:
        x, y = proj.forward(ring[:, 0], ring[:, 1])
        u, v = grid.world_to_pixel(x, y)
        return list(zip(np.atleast_1d(u).tolist(), np.atleast_1d(v).tolist(), strict=True))

    # Higher priorities paint over lower; of two areas of one priority the smaller
    # paints over the larger it lies in (a depot in a district of the same rank).
    def paint_order(shape: _Shape) -> tuple[int, float, int]:
        if shape.geometry != "area":
            return (shape.priority, 0.0, shape.order)
        lon, lat = shape.rings[0][:, 0], shape.rings[0][:, 1]
        area = 0.5 * abs(float(np.dot(lon, np.roll(lat, 1)) - np.dot(lat, np.roll(lon, 1))))
        return (shape.priority, -area, shape.order)

    for shape in sorted(extract.shapes, key=paint_order):
        value, h = index[shape.cls], shape.height
        if shape.geometry == "point":
            (u, v), r = pixels(shape.rings[0])[0], max(shape.width / 2 / resolution, 0.0)
            if r < 0.75:
                draw_l.point((u, v), fill=value)
                draw_h.point((u, v), fill=h)
            else:
                box = (u - r, v - r, u + r, v + r)
                draw_l.ellipse(box, fill=value)
                draw_h.ellipse(box, fill=h)
        elif shape.geometry == "line":
            pts = pixels(shape.rings[0])
            w = max(1, int(round(shape.width / resolution)))
            if w == 2:
                _band(draw_l, draw_h, pts, max(shape.width / resolution - 0.5, 1.5), value, h)
                continue
            draw_l.line(pts, fill=value, width=w, joint="curve" if w > 2 else None)
            draw_h.line(pts, fill=h, width=w, joint="curve" if w > 2 else None)
        else:
            outer = pixels(shape.rings[0])
            if len(outer) < 3:
                continue
            if not shape.holes:
                draw_l.polygon(outer, fill=value)
                draw_h.polygon(outer, fill=h)
                continue
            # Holes must show what lies under the area, so paint through a mask.
            mask = Image.new("1", (width, height), 0)
            draw_m = ImageDraw.Draw(mask)
            draw_m.polygon(outer, fill=1)
            for hole in shape.rings[1:]:
                if len(hole) >= 3:
                    draw_m.polygon(pixels(hole), fill=0)
            labels.paste(value, mask=mask)
            heights.paste(h, mask=mask)
    return (np.asarray(labels, np.uint8).copy(), np.asarray(heights, np.float32).copy(), proj, grid)


# ---------------------------------------------------------------------- elevation
@dataclass(frozen=True)
class Dem:
    """A digital elevation model: ``values`` (rows, cols) metres, georeferenced when ``crs`` is set."""

    values: NDArray[np.float32]
    transform: Any | None = None  # affine.Affine of a GeoTIFF: (col, row) -> (X, Y) in the CRS
    crs: Any | None = None


def load_dem(path: str | Path) -> Dem:
    """Read a DEM: GeoTIFF (``.tif``, needs ``rasterio``), ``.npy`` or ESRI ASCII grid (``.asc``)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"No elevation file at {path}.")
    suffix = path.suffix.lower()
    if suffix in (".tif", ".tiff"):
        try:
            import rasterio  # optional (the geo extra): only GeoTIFF DEMs need it
        except ImportError as exc:
            raise ValueError(
                "Reading a GeoTIFF DEM needs rasterio: pip install 'stealthnav[geo]'."
            ) from exc
        try:
            with rasterio.open(path) as src:
                values = src.read(1, masked=True).astype(np.float64)
                return Dem(_fill_nodata(values.filled(np.nan), path), src.transform, src.crs)
        except rasterio.errors.RasterioError as exc:
            raise ValueError(f"{path.name} is not a readable GeoTIFF: {exc}") from exc
    if suffix == ".npy":
        try:
            values = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise ValueError(f"{path.name} is not a readable .npy array: {exc}") from exc
        if values.ndim != 2 or not np.issubdtype(values.dtype, np.number):
            raise ValueError(
                f"{path.name} must hold a 2-D numeric array of heights; got {values.dtype} {values.shape}."
            )
        return Dem(_fill_nodata(values.astype(np.float64), path))
    if suffix == ".asc":
        return Dem(_fill_nodata(_read_ascii_grid(path), path))
    raise ValueError(
        f"Unknown DEM format '{suffix}': use a GeoTIFF (.tif), .npy or ESRI ASCII grid (.asc)."
    )


def _read_ascii_grid(path: Path) -> NDArray[np.float64]:
    header: dict[str, float] = {}
    with path.open() as fh:
        lines = fh.read().splitlines()
    i = 0
    while i < len(lines) and re.match(r"^\s*[A-Za-z_]+\s", lines[i]):
        key, value = lines[i].split()[:2]
        header[key.lower()] = float(value)
        i += 1
    try:
        ncols, nrows = int(header["ncols"]), int(header["nrows"])
        values = np.array(" ".join(lines[i:]).split(), dtype=np.float64)
        values = values.reshape(nrows, ncols)
    except (KeyError, ValueError) as exc:
        raise ValueError(
            f"{path.name} is not a valid ESRI ASCII grid (ncols, nrows, then the values): {exc}"
        ) from exc
    nodata = header.get("nodata_value")
    if nodata is not None:
        values[values == nodata] = np.nan
    return values


def _fill_nodata(values: NDArray[np.float64], path: Path) -> NDArray[np.float32]:
    """Missing heights take the value of the nearest known cell."""
    missing = ~np.isfinite(values)
    if missing.all():
        raise ValueError(f"{path.name} holds no valid heights.")
    if missing.any():
        idx = ndimage.distance_transform_edt(missing, return_distances=False, return_indices=True)
        values = values[tuple(idx)]
    return values.astype(np.float32)


def dem_to_grid(
    dem: Dem,
    grid: Grid,
    *,
    projection: LocalProjection | None = None,
    stretch: bool = False,
    vertical_scale: float = 1.0,
) -> NDArray[np.float32]:
    """Sample ``dem`` at every cell centre of ``grid`` (bilinear), in metres above its minimum.

    A georeferenced DEM is sampled where each cell lies (through ``projection``,
    the grid's lon/lat frame); it must cover the grid. An ungeoreferenced one,
    or any with ``stretch``, is stretched over the whole grid. ``vertical_scale``
    scales the heights (to keep real relief in proportion when a DEM is stretched
    over a smaller area).
    """
    rows, cols = np.mgrid[0 : grid.height, 0 : grid.width]
    src_h, src_w = dem.values.shape
    if dem.transform is not None and projection is not None and not stretch:
        x, y = grid.cell_to_world(rows.ravel(), cols.ravel())
        lon, lat = projection.inverse(np.asarray(x), np.asarray(y))
        if dem.crs is not None and not dem.crs.is_geographic:
            from rasterio.warp import transform as warp  # optional: a projected DEM only

            xs, ys = warp("EPSG:4326", dem.crs, lon.tolist(), lat.tolist())
            lon, lat = np.asarray(xs), np.asarray(ys)
        inv = ~dem.transform
        c, r = inv @ (lon, lat)
        c, r = np.asarray(c) - 0.5, np.asarray(r) - 0.5
        if c.min() < -0.5 or r.min() < -0.5 or c.max() > src_w - 0.5 or r.max() > src_h - 0.5:
            raise ValueError(
                "The DEM does not cover the map area: give a DEM of this place, or stretch it over the map (--dem-stretch)."
            )
        coords = np.stack([r, c])
    else:
        r = (rows.ravel() + 0.5) * src_h / grid.height - 0.5
        c = (cols.ravel() + 0.5) * src_w / grid.width - 0.5
        coords = np.stack([r, c])
    sampled = ndimage.map_coordinates(
        dem.values.astype(np.float64), coords, order=1, mode="nearest"
    )
    sampled = (sampled - sampled.min()) * vertical_scale
    return sampled.reshape(grid.shape).astype(np.float32)


# ---------------------------------------------------------------------- the import
def import_osm(
    path: str | Path,
    *,
    resolution: float = 1.0,
    bbox: tuple[float, float, float, float] | None = None,
    dem: str | Path | Dem | None = None,
    dem_stretch: bool = False,
    rules: Sequence[TagRule] | str | Path = DEFAULT_RULES,
    background: str = BACKGROUND,
    name: str | None = None,
    fmt: str | None = None,
    label: str | None = None,
) -> World:
    """A world from an OpenStreetMap extract, optionally with a DEM for the ground.

    Examples
    --------
    >>> world = import_osm("Helsinki.osm.pbf", resolution=2.0)  # doctest: +SKIP
    >>> world.attribution  # doctest: +SKIP
    '© OpenStreetMap contributors'
    """
    if not isinstance(rules, Sequence) or isinstance(rules, str):
        rules = load_rules(rules)
    extract = read_osm(path, rules, fmt=fmt, label=label)
    labels, heights, proj, grid = rasterise(
        extract, bbox=bbox, resolution=resolution, background=background
    )
    elevation = np.zeros(grid.shape, np.float32)
    if dem is not None:
        dem = dem if isinstance(dem, Dem) else load_dem(dem)
        elevation = dem_to_grid(dem, grid, projection=proj, stretch=dem_stretch)
    classes = DEFAULT_CLASSES
    return World(
        classes=classes,
        labels=labels,
        elevation=elevation,
        object_height=heights,
        groups=present_groups(DEFAULT_GROUPS, classes, labels),
        lethal=DEFAULT_LETHAL,
        resolution=resolution,
        origin=grid.origin,
        name=name or Path(path).name.split(".")[0],
        attribution=OSM_ATTRIBUTION,
    )


def rule_table(rules: Iterable[TagRule] = DEFAULT_RULES) -> str:
    """The rules as a markdown table (for ``docs/osm.md`` and ``--help``)."""
    rows = ["| tags | geometry | class | width m | priority |", "|---|---|---|---|---|"]
    for r in sorted(rules, key=lambda r: (r.priority, r.cls)):
        tags = ", ".join(f"`{k}={'|'.join(v)}`" if v else f"`{k}=*`" for k, v in r.tags.items())
        if r.unless:
            tags += " unless " + ", ".join(
                f"`{k}={'|'.join(v)}`" if v else f"`{k}=*`" for k, v in r.unless.items()
            )
        rows.append(f"| {tags} | {r.geometry} | {r.cls} | {r.width:g} | {r.priority} |")
    return "\n".join(rows)
