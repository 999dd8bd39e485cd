"""Keep-out zones: polygons the robot must never enter, as a lethal costmap layer.

The thesis calls for an "external constraint layer" of places the robot must
not go, whatever the learned costs say; Nav2's ``KeepoutFilter`` is the same
idea on the robot. A :class:`KeepoutZone` is a named polygon (optionally with
holes) in metres, in the map frame. Zones come from the API's form
``[{"name": ..., "polygon": [[x, y], ...], "holes": [...]}]`` or from GeoJSON
(``Polygon``, ``MultiPolygon``, ``Feature`` / ``FeatureCollection`` with a
``name`` property), through :func:`parse_keepout`; each is checked (enough
vertices, finite numbers, a non-zero area, no edge crossing another, holes
inside the outline), and every refusal is a :class:`KeepoutError` saying which
zone and why.

:func:`rasterize_zones` marks the cells whose *centre* lies inside a zone
(holes excluded), exactly, by an even-odd scanline over the cell-centre rows:
the same rule as the point-in-polygon test of W. R. Franklin's PNPOLY (a point
is inside when a ray from it crosses the outline an odd number of times, edges
half-open in y). Zones may be non-convex and may lie partly or wholly off the
map. In :func:`backend.planning.build_costmap` the zone cells join the world's
lethal cells as the obstacles the inflation layer inflates around, so that the
robot's footprint, not only its centre, stays out.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.planning.costs import FREE, LETHAL
from backend.planning.layers import Layer
from backend.world.geojson import geojson_features
from backend.world.geometry import signed_area
from backend.world.grid import Grid

MAX_VERTICES = 10_000
"""The most vertices one zone may have, over its outline and holes."""
MAX_ZONES = 1_000
"""The most zones one request may give."""
MAX_NAME_LENGTH = 200
"""The longest zone name, in characters."""
MAX_COORDINATE_M = 1e9
"""The largest |x| or |y| of a vertex, metres: a million kilometres is no place on a map."""
MAX_FILE_BYTES = 16 << 20
"""The largest keep-out file :func:`load_keepout` reads."""

_ITEM_KEYS = frozenset({"name", "polygon", "holes"})


class KeepoutError(ValueError):
    """A keep-out zone that cannot be used; the message says which one and why."""


@dataclass(frozen=True, eq=False)
class KeepoutZone:
    """A named polygon the robot must not enter, in metres, in the map frame.

    Examples
    --------
    >>> zone = KeepoutZone("pond", [[0, 0], [4, 0], [4, 3], [0, 3]])
    >>> zone.area_m2, zone.contains([[1.0, 1.0], [5.0, 1.0]]).tolist()
    (12.0, [True, False])
    """

    name: str
    polygon: NDArray[np.float64]
    """(N, 2) float64 [x, y] vertices of the outline, not repeating the first at the end."""
    holes: tuple[NDArray[np.float64], ...] = field(default_factory=tuple)
    """(M, 2) float64 rings inside the outline that are not part of the zone."""

    def __post_init__(self) -> None:
        name = self.name
        if not isinstance(name, str) or not name.strip():
            raise KeepoutError(f"A keep-out zone needs a name (a non-empty string); got {name!r}.")
        name = name.strip()
        if len(name) > MAX_NAME_LENGTH or "\x00" in name:
            raise KeepoutError(
                f"Keep-out zone name {name[:40]!r}... must be at most {MAX_NAME_LENGTH} "
                "characters, without NUL characters."
            )
        outline = _ring(self.polygon, name, "outline")
        holes = tuple(_ring(h, name, f"hole {i + 1}") for i, h in enumerate(self.holes))
        rings = (outline, *holes)
        total = sum(len(r) for r in rings)
        if total > MAX_VERTICES:
            raise KeepoutError(
                f"Keep-out zone '{name}' has {total} vertices; at most {MAX_VERTICES} are "
                "accepted. Simplify its outline."
            )
        _check_crossings(rings, name)
        for ring, what in zip(
            rings, ("outline", *(f"hole {i + 1}" for i in range(len(holes)))), strict=True
        ):
            # a simple ring has an area; this catches outlines too small for floating point
            if signed_area(ring) == 0.0:
                raise KeepoutError(f"Keep-out zone '{name}': its {what} has no area.")
        for i, hole in enumerate(holes):
            # No edges cross, so one vertex tells on which side a whole ring lies.
            if not _inside(outline, hole[:1])[0]:
                raise KeepoutError(
                    f"Keep-out zone '{name}': hole {i + 1} lies outside the zone's outline; a "
                    "hole must be inside it."
                )
            for j, other in enumerate(holes):
                if j != i and _inside(other, hole[:1])[0]:
                    raise KeepoutError(
                        f"Keep-out zone '{name}': hole {i + 1} lies inside hole {j + 1}; holes "
                        "must not nest (draw the inner part as a zone of its own)."
                    )
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "polygon", outline)
        object.__setattr__(self, "holes", holes)

    @property
    def rings(self) -> tuple[NDArray[np.float64], ...]:
        """The outline, then the holes."""
        return (self.polygon, *self.holes)

    @property
    def area_m2(self) -> float:
        """Area in square metres (the outline's less its holes')."""
        return abs(signed_area(self.polygon)) - sum(abs(signed_area(h)) for h in self.holes)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the outline, metres."""
        p = self.polygon
        return (
            float(p[:, 0].min()),
            float(p[:, 0].max()),
            float(p[:, 1].min()),
            float(p[:, 1].max()),
        )

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """(N,) whether each [x, y] point lies inside the zone (outside its holes)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        inside = _inside(self.polygon, p)
        for hole in self.holes:
            inside &= ~_inside(hole, p)
        return inside

    def to_dict(self) -> dict[str, Any]:
        """The API's JSON form: ``{"name", "polygon": [[x, y], ...], "holes": [...]}``."""
        return {
            "name": self.name,
            "polygon": self.polygon.tolist(),
            "holes": [h.tolist() for h in self.holes],
        }

    def to_geojson(self) -> dict[str, Any]:
        """A GeoJSON ``Feature`` (closed rings, coordinates in map metres) named ``name``."""
        rings = [np.vstack([r, r[:1]]).tolist() for r in self.rings]
        return {
            "type": "Feature",
            "properties": {"name": self.name},
            "geometry": {"type": "Polygon", "coordinates": rings},
        }


# ---------------------------------------------------------------------- geometry
def _inside(ring: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(N,) even-odd point-in-polygon (PNPOLY's rule, edges half-open in y)."""
    inside = np.zeros(len(points), np.bool_)
    px, py = points[:, 0], points[:, 1]
    xj, yj = ring[-1]
    for xi, yi in ring:
        crosses = (yi > py) != (yj > py)
        if crosses.any():
            x_at = xi + (py - yi) * (xj - xi) / np.where(crosses, yj - yi, 1.0)
            inside ^= crosses & (px < x_at)
        xj, yj = xi, yi
    return inside


def _ring(vertices: ArrayLike, name: str, what: str) -> NDArray[np.float64]:
    """A checked (N, 2) ring: finite, the closing vertex and repeated vertices dropped."""
    try:
        arr = np.asarray(vertices, dtype=np.float64)
    except (TypeError, ValueError):
        raise KeepoutError(
            f"Keep-out zone '{name}': its {what} must be a list of [x, y] pairs of numbers."
        ) from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise KeepoutError(
            f"Keep-out zone '{name}': its {what} must be a list of [x, y] pairs; got an array "
            f"of shape {arr.shape}."
        )
    if not np.isfinite(arr).all():
        k = int(np.argmax(~np.isfinite(arr).all(axis=1)))
        raise KeepoutError(
            f"Keep-out zone '{name}': vertex {k + 1} of its {what} is not a pair of finite "
            f"numbers ({arr[k].tolist()})."
        )
    far = np.abs(arr).max(axis=1) > MAX_COORDINATE_M
    if far.any():
        k = int(np.argmax(far))
        raise KeepoutError(
            f"Keep-out zone '{name}': vertex {k + 1} of its {what} ({arr[k].tolist()}) is more "
            f"than {MAX_COORDINATE_M:g} m from the origin; give map coordinates in metres."
        )
    if len(arr) > MAX_VERTICES:
        raise KeepoutError(
            f"Keep-out zone '{name}': its {what} has {len(arr)} vertices; at most "
            f"{MAX_VERTICES} are accepted."
        )
    # GeoJSON closes rings by repeating the first vertex; a drawn outline may repeat a click.
    keep = np.ones(len(arr), np.bool_)
    if len(arr) > 1:
        keep[1:] = np.any(arr[1:] != arr[:-1], axis=1)
    ring = arr[keep]
    if len(ring) > 1 and np.array_equal(ring[0], ring[-1]):
        ring = ring[:-1]
    if len(ring) < 3:
        raise KeepoutError(
            f"Keep-out zone '{name}': its {what} has {len(ring)} distinct vertices; a polygon "
            "needs at least 3."
        )
    return np.ascontiguousarray(ring)


@numba.njit(cache=True, nogil=True)
def _orient(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> int:
    d = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    return 1 if d > 0 else (-1 if d < 0 else 0)


@numba.njit(cache=True, nogil=True)
def _on_segment(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> bool:
    """Whether c, collinear with a-b, lies on the closed segment a-b."""
    return min(ax, bx) <= cx <= max(ax, bx) and min(ay, by) <= cy <= max(ay, by)


@numba.njit(cache=True, nogil=True)
def _segments_touch(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float, dy: float
) -> bool:  # pragma: no cover - compiled
    """Whether the closed segments a-b and c-d share a point."""
    o1 = _orient(ax, ay, bx, by, cx, cy)
    o2 = _orient(ax, ay, bx, by, dx, dy)
    o3 = _orient(cx, cy, dx, dy, ax, ay)
    o4 = _orient(cx, cy, dx, dy, bx, by)
    if o1 != o2 and o3 != o4:
        return True
    return (
        (o1 == 0 and _on_segment(ax, ay, bx, by, cx, cy))
        or (o2 == 0 and _on_segment(ax, ay, bx, by, dx, dy))
        or (o3 == 0 and _on_segment(cx, cy, dx, dy, ax, ay))
        or (o4 == 0 and _on_segment(cx, cy, dx, dy, bx, by))
    )


@numba.njit(cache=True, nogil=True)
def _first_crossing(
    x0: NDArray[np.float64],
    y0: NDArray[np.float64],
    x1: NDArray[np.float64],
    y1: NDArray[np.float64],
    ring_start: NDArray[np.int64],
    ring_end: NDArray[np.int64],
    ring_of: NDArray[np.int64],
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The first pair of edges (i, j) that cross or touch, other than neighbours meeting at
    their shared vertex; (-1, -1) when there is none.

    Edge ``k`` runs from (x0[k], y0[k]) to (x1[k], y1[k]); the edges of ring ``r`` are
    ``ring_start[r]..ring_end[r] - 1``, in order, the last closing the ring.
    """
    n = x0.size
    for i in range(n):
        r = ring_of[i]
        i_next = i + 1 if i + 1 < ring_end[r] else ring_start[r]
        axmin = min(x0[i], x1[i])
        axmax = max(x0[i], x1[i])
        aymin = min(y0[i], y1[i])
        aymax = max(y0[i], y1[i])
        # the edge folding back onto the next one: a spike of zero width
        dx1 = x1[i] - x0[i]
        dy1 = y1[i] - y0[i]
        dx2 = x1[i_next] - x0[i_next]
        dy2 = y1[i_next] - y0[i_next]
        if dx1 * dy2 - dy1 * dx2 == 0 and dx1 * dx2 + dy1 * dy2 < 0:
            return i, i_next
        for j in range(i + 1, n):
            if max(x0[j], x1[j]) < axmin or min(x0[j], x1[j]) > axmax:
                continue
            if max(y0[j], y1[j]) < aymin or min(y0[j], y1[j]) > aymax:
                continue
            if ring_of[j] == r and (
                j == i_next or i == (j + 1 if j + 1 < ring_end[r] else ring_start[r])
            ):
                continue  # neighbours share a vertex; only their folding back counts (above)
            if _segments_touch(x0[i], y0[i], x1[i], y1[i], x0[j], y0[j], x1[j], y1[j]):
                return i, j
    return -1, -1


def _check_crossings(rings: Sequence[NDArray[np.float64]], name: str) -> None:
    starts = np.cumsum([0] + [len(r) for r in rings[:-1]]).astype(np.int64)
    ends = starts + np.array([len(r) for r in rings], np.int64)
    a = np.concatenate(rings)
    b = np.concatenate([np.roll(r, -1, axis=0) for r in rings])
    ring_of = np.repeat(np.arange(len(rings), dtype=np.int64), [len(r) for r in rings])
    i, j = _first_crossing(a[:, 0], a[:, 1], b[:, 0], b[:, 1], starts, ends, ring_of)
    if i < 0:
        return

    def edge(k: int) -> str:
        r = int(ring_of[k])
        where = "the outline" if r == 0 else f"hole {r}"
        p, q = (f"[{v[0]:g}, {v[1]:g}]" for v in (a[k], b[k]))
        return f"edge {k - int(starts[r]) + 1} of {where} ({p} to {q})"

    raise KeepoutError(
        f"Keep-out zone '{name}': {edge(i)} crosses or touches {edge(j)}; draw the zone so "
        "that no edge meets another except at their shared vertex."
    )


# ---------------------------------------------------------------------- parsing
def _zone_name(value: Any, default: str, where: str) -> str:
    if value is None or (isinstance(value, str) and not value.strip()):
        return default
    if not isinstance(value, str):
        raise KeepoutError(f"The name of {where} must be a string; got {value!r}.")
    return value


def _from_item(item: Any, index: int) -> KeepoutZone:
    where = f"keep-out zone {index + 1}"
    if not isinstance(item, Mapping):
        raise KeepoutError(
            f'{where.capitalize()} must be an object {{"name": ..., "polygon": [[x, y], '
            f"...]}}; got {type(item).__name__}."
        )
    unknown = sorted(set(item) - _ITEM_KEYS)
    if unknown:
        raise KeepoutError(
            f"{where.capitalize()} has unknown field(s) {', '.join(map(repr, unknown))}; a "
            f"zone has {', '.join(sorted(_ITEM_KEYS))}."
        )
    if "polygon" not in item:
        raise KeepoutError(f"{where.capitalize()} has no 'polygon' (a list of [x, y] vertices).")
    name = _zone_name(item.get("name"), f"zone {index + 1}", where)
    holes = item.get("holes") or []
    if not isinstance(holes, list):
        raise KeepoutError(f"The holes of {where} must be a list of rings of [x, y] vertices.")
    return KeepoutZone(name, item["polygon"], tuple(holes))


def _geometry_zones(geometry: Any, name: str, where: str) -> list[KeepoutZone]:
    if not isinstance(geometry, Mapping):
        raise KeepoutError(f"{where.capitalize()} has no geometry; give a Polygon or MultiPolygon.")
    kind = geometry.get("type")
    coords = geometry.get("coordinates")
    if kind == "Polygon":
        polygons = [coords]
    elif kind == "MultiPolygon":
        if not isinstance(coords, list) or not coords:
            raise KeepoutError(f"{where.capitalize()} is a MultiPolygon without polygons.")
        polygons = coords
    elif kind == "GeometryCollection":
        out: list[KeepoutZone] = []
        for g in geometry.get("geometries") or []:
            out.extend(_geometry_zones(g, name, where))
        return out
    else:
        raise KeepoutError(
            f"{where.capitalize()} is a {kind}; a keep-out zone must be a Polygon or a "
            "MultiPolygon."
        )
    zones = []
    for rings in polygons:
        if not isinstance(rings, list) or not rings:
            raise KeepoutError(
                f"{where.capitalize()} has a polygon without rings; GeoJSON gives a polygon as "
                "[outline, hole, ...], each ring a list of [x, y] positions."
            )
        # GeoJSON positions may carry an altitude: keep x and y.
        flat = [_positions(r, name) for r in rings]
        zones.append(KeepoutZone(name, flat[0], tuple(flat[1:])))
    return zones


def _positions(ring: Any, name: str) -> NDArray[np.float64]:
    if not isinstance(ring, list) or not all(
        isinstance(p, list | tuple) and len(p) >= 2 for p in ring
    ):
        raise KeepoutError(f"Keep-out zone '{name}': a ring must be a list of [x, y] positions.")
    return _ring([p[:2] for p in ring], name, "ring")


def parse_keepout(data: Any) -> tuple[KeepoutZone, ...]:
    """Keep-out zones from the API's list form, from GeoJSON, or from JSON text of either.

    Parameters
    ----------
    data
        ``[{"name": ..., "polygon": [[x, y], ...], "holes": [[[x, y], ...], ...]}, ...]``
        (``holes`` optional, ``name`` defaults to "zone N"); or a GeoJSON ``Polygon``,
        ``MultiPolygon``, ``Feature`` or ``FeatureCollection`` in map metres, each
        feature named by its ``name`` property (a MultiPolygon gives one zone per
        polygon, all with that name); or ``str`` / ``bytes`` holding either as JSON.
        ``None`` gives no zones.

    Raises
    ------
    KeepoutError
        Naming the zone and what is wrong with it.

    Examples
    --------
    >>> zones = parse_keepout([{"name": "pond", "polygon": [[0, 0], [2, 0], [2, 2]]}])
    >>> zones[0].name, zones[0].polygon.shape
    ('pond', (3, 2))
    >>> parse_keepout({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 1], [0, 0]]]})[0].name
    'zone 1'
    """
    if data is None:
        return ()
    if isinstance(data, bytes | str):
        try:
            data = json.loads(data)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise KeepoutError(f"The keep-out zones are not valid JSON: {exc}.") from None
    if isinstance(data, list):
        if len(data) > MAX_ZONES:
            raise KeepoutError(f"{len(data)} keep-out zones were given; at most {MAX_ZONES}.")
        return tuple(_from_item(item, i) for i, item in enumerate(data))
    if not isinstance(data, Mapping) or "type" not in data:
        raise KeepoutError(
            'Keep-out zones must be a list of {"name", "polygon"} objects or GeoJSON '
            f"(a Polygon, MultiPolygon, Feature or FeatureCollection); got {type(data).__name__}."
        )
    zones: list[KeepoutZone] = []
    for i, (geometry, props) in enumerate(
        geojson_features(data, what="the keep-out zones", error=KeepoutError)
    ):
        where = f"feature {i + 1}"
        name = _zone_name(props.get("name"), f"zone {i + 1}", where)
        zones.extend(_geometry_zones(geometry, name, where))
        if len(zones) > MAX_ZONES:
            raise KeepoutError(f"More than {MAX_ZONES} keep-out zones were given.")
    return tuple(zones)


def load_keepout(path: str | Path) -> tuple[KeepoutZone, ...]:
    """Keep-out zones from a ``.geojson`` / ``.json`` file (see :func:`parse_keepout`)."""
    p = Path(path)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise KeepoutError(f"Cannot read the keep-out file {p}: {exc.strerror}.") from None
    if size > MAX_FILE_BYTES:
        raise KeepoutError(
            f"The keep-out file {p} is {size / 2**20:.0f} MiB; at most "
            f"{MAX_FILE_BYTES >> 20} MiB is read."
        )
    return parse_keepout(p.read_bytes())


def zones_geojson(zones: Sequence[KeepoutZone]) -> dict[str, Any]:
    """A GeoJSON ``FeatureCollection`` of the zones (map metres), as :func:`parse_keepout` reads."""
    return {"type": "FeatureCollection", "features": [z.to_geojson() for z in zones]}


# ---------------------------------------------------------------------- rasterisation
def _centre_columns(x: NDArray[np.float64], grid: Grid) -> NDArray[np.int64]:
    """For each x, the first column whose cell centre is at x or beyond (may lie off the grid)."""
    ox, res = grid.origin[0], grid.resolution
    # far-off coordinates are clipped first: they would overflow an integer
    c = np.clip(np.ceil((x - ox) / res - 0.5), -1, grid.width + 1).astype(np.int64)
    # the estimate may be one off where x is within rounding of a centre: settle it exactly
    c -= (ox + (c - 1 + 0.5) * res) >= x
    c += (ox + (c + 0.5) * res) < x
    return c


def zone_mask(zone: KeepoutZone, grid: Grid) -> NDArray[np.bool_]:
    """(H, W) bool: the cells whose centre lies inside ``zone`` (outside its holes).

    Examples
    --------
    >>> from backend.world import Grid
    >>> zone = KeepoutZone("square", [[1, 1], [3, 1], [3, 3], [1, 3]])
    >>> zone_mask(zone, Grid(4, 4)).astype(int).tolist()
    [[0, 0, 0, 0], [0, 1, 1, 0], [0, 1, 1, 0], [0, 0, 0, 0]]
    """
    h, w = grid.shape
    out = np.zeros((h, w), np.bool_)
    oy, res = grid.origin[1], grid.resolution
    edges_a = np.concatenate(zone.rings)
    edges_b = np.concatenate([np.roll(r, -1, axis=0) for r in zone.rings])
    ya, yb = edges_a[:, 1], edges_b[:, 1]
    lo, hi = np.minimum(ya, yb), np.maximum(ya, yb)
    # rows whose centre y_r = oy + (H - r - 0.5) res may lie in [lo, hi), with one row to spare
    r_first = np.clip(np.floor(h - 0.5 - (hi - oy) / res), 0, h).astype(np.int64)
    r_last = np.clip(np.floor(h - 0.5 - (lo - oy) / res) + 1, -1, h - 1).astype(np.int64)
    counts = np.maximum(r_last - r_first + 1, 0)
    if counts.sum() == 0:
        return out
    edge = np.repeat(np.arange(len(edges_a)), counts)
    row = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts) + r_first[edge]
    yc = oy + (h - row - 0.5) * res
    xi, yi = edges_a[edge, 0], ya[edge]
    xj, yj = edges_b[edge, 0], yb[edge]
    crosses = (yi > yc) != (yj > yc)
    row, yc = row[crosses], yc[crosses]
    xi, yi, xj, yj = xi[crosses], yi[crosses], xj[crosses], yj[crosses]
    if row.size == 0:
        return out
    x_at = xi + (yc - yi) * (xj - xi) / (yj - yi)
    order = np.lexsort((x_at, row))
    row, x_at = row[order], x_at[order]
    # even-odd: each row's sorted crossings pair up as [enter, leave) intervals
    cols = np.clip(_centre_columns(x_at, grid), 0, w)
    r0 = int(row.min())
    diff = np.zeros((int(row.max()) - r0 + 1, w + 1), np.int32)
    np.add.at(diff, (row[0::2] - r0, cols[0::2]), 1)
    np.add.at(diff, (row[1::2] - r0, cols[1::2]), -1)
    out[r0 : r0 + diff.shape[0]] = np.cumsum(diff, axis=1)[:, :w] > 0
    return out


def rasterize_zones(zones: Sequence[KeepoutZone], grid: Grid) -> NDArray[np.int32]:
    """(H, W) int32: the index of the first zone whose inside holds each cell's centre, -1 elsewhere.

    Examples
    --------
    >>> from backend.world import Grid
    >>> a = KeepoutZone("a", [[0, 0], [2, 0], [2, 1], [0, 1]])
    >>> b = KeepoutZone("b", [[1, 0], [3, 0], [3, 1], [1, 1]])
    >>> rasterize_zones([a, b], Grid(1, 3)).tolist()
    [[0, 0, 1]]
    """
    index = np.full(grid.shape, -1, np.int32)
    for k, zone in enumerate(zones):
        np.copyto(index, k, where=zone_mask(zone, grid) & (index < 0))
    return index


def keepout_layer(index: NDArray[np.int32]) -> Layer:
    """The ``keepout`` costmap layer (combined by ``maximum``): lethal on zone cells."""
    return Layer("keepout", np.where(index >= 0, LETHAL, FREE).astype(np.uint8), "maximum")


def zone_at(
    zones: Sequence[KeepoutZone],
    point: ArrayLike,
    index: NDArray[np.int32] | None = None,
    cell: tuple[int, int] | None = None,
) -> KeepoutZone | None:
    """The zone holding the [x, y] ``point`` (or its ``cell`` in the raster ``index``), if any."""
    p = np.asarray(point, dtype=np.float64).reshape(1, 2)
    for zone in zones:
        if zone.contains(p)[0]:
            return zone
    if index is not None and cell is not None and index[cell] >= 0:
        return zones[int(index[cell])]
    return None


def nearest_zone(
    zones: Sequence[KeepoutZone],
    index: NDArray[np.int32],
    grid: Grid,
    cell: tuple[int, int],
    radius: float,
) -> KeepoutZone | None:
    """The zone with a cell whose centre is nearest to ``cell``'s, within ``radius`` metres."""
    r, c = cell
    k = int(math.ceil(radius / grid.resolution))
    r0, c0 = max(r - k, 0), max(c - k, 0)
    window = index[r0 : r + k + 1, c0 : c + k + 1]
    rows, cols = np.nonzero(window >= 0)
    if rows.size == 0:
        return None
    d = np.hypot(rows + r0 - r, cols + c0 - c) * grid.resolution
    best = int(np.argmin(d))
    if d[best] > radius:
        return None
    return zones[int(window[rows[best], cols[best]])]
