"""Areas and coastlines cut by an extract's edge, closed along its bounding box.

An extract keeps every way that touches its area but drops the nodes outside
it, so a lake or a multipolygon that crosses the edge has rings that no longer
close, and osmium's area assembler drops it. Coastlines (``natural=coastline``)
are only ever lines. Both are closed here the way osmium's coastline tool does
it: the ways are joined end to end by node id into chains, the chains are cut
where their nodes are missing and clipped to the extract's bounding box, each
open end is put on the box's boundary (the nearest point of it), and each piece
is closed by walking counter-clockwise along the boundary from where it leaves
the box to where the next piece enters it.

Which side of a piece is inside: an area's ring is turned counter-clockwise
(from the signed area of the nodes of it the file holds) so that its interior
is on the left. When those nodes span less than half the area that puts inside
the box (a building's one wall along the edge says little about its
orientation), the smaller of the two sides is taken instead: most features are
smaller than the extract that cuts them. A coastline has the land on its left
and the sea on its right (OpenStreetMap's convention): reversed, the sea is on
the left. A closed coastline ring that lies inside the box is an island when it
runs counter-clockwise (land inside) and a sea when clockwise.

Coordinates are longitude and latitude; lengths are compared after scaling
longitude by the cosine of the box's latitude (metres in the same proportion).
"""

from __future__ import annotations

import math
from collections import defaultdict, deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.world.geometry import signed_area

Box = tuple[float, float, float, float]  # min lon, min lat, max lon, max lat
Ring = NDArray[np.float64]  # (N, 2) lon/lat, first point not repeated at the end

# An open end further than this share of the box's shorter side from the boundary
# is not an edge cut (a broken or unfinished ring): that area is left out.
END_TOLERANCE = 0.1


@dataclass
class _Way:
    refs: NDArray[np.int64]
    coords: NDArray[np.float64]  # (N, 2); NaN where the node is missing from the file


@dataclass
class CutArea:
    """An area rebuilt from its cut rings: ``rings`` is the outer ring, then ``holes`` holes."""

    tags: dict[str, str]
    rings: list[Ring]
    holes: int


@dataclass
class EdgeWays:
    """What the main pass over a file must keep to close cut areas and coastlines.

    Made by :meth:`prepare` (one quick pass over the file's relations), fed every
    way (:meth:`see_way`) and every assembled area (:meth:`see_area`), then asked
    for :meth:`cut_areas` and :meth:`sea`.
    """

    is_area: Callable[[Mapping[str, str]], bool]
    header_box: Box | None = None
    relations: dict[int, tuple[dict[str, str], list[tuple[int, str]]]] = field(default_factory=dict)
    member_ways: set[int] = field(default_factory=set)
    ways: dict[int, _Way] = field(default_factory=dict)
    cut_ways: list[tuple[int, dict[str, str]]] = field(default_factory=list)
    coastline: list[int] = field(default_factory=list)
    assembled_relations: set[int] = field(default_factory=set)

    @classmethod
    def prepare(
        cls, osmium: Any, file: Any, is_area: Callable[[Mapping[str, str]], bool]
    ) -> EdgeWays:
        """Read the file's header box and its multipolygon relations that ``is_area`` accepts."""
        edges = cls(is_area)
        reader = osmium.io.Reader(file, osmium.osm.NOTHING)
        try:
            box = reader.header().box()
            if box.valid():
                edges.header_box = (
                    box.bottom_left.lon,
                    box.bottom_left.lat,
                    box.top_right.lon,
                    box.top_right.lat,
                )
        finally:
            reader.close()
        for rel in osmium.FileProcessor(file, osmium.osm.RELATION):
            tags = {t.k: t.v for t in rel.tags}
            if tags.get("type") not in ("multipolygon", "boundary") or not is_area(tags):
                continue
            members = [(m.ref, m.role) for m in rel.members if m.type == "w"]
            edges.relations[rel.id] = (tags, members)
            edges.member_ways.update(ref for ref, _ in members)
        return edges

    def see_way(self, way: Any, tags: Mapping[str, str]) -> None:
        """Keep a way that is a multipolygon member, a coastline, or an area ring the file cut."""
        member = way.id in self.member_ways
        coast = tags.get("natural") == "coastline"
        nodes = way.nodes
        closed = len(nodes) >= 4 and nodes[0].ref == nodes[len(nodes) - 1].ref
        candidate = closed and bool(tags) and self.is_area(tags)
        if candidate and all(n.location.valid() for n in nodes):
            candidate = False  # complete: osmium assembles it
        if not (member or coast or candidate):
            return
        refs = np.array([n.ref for n in nodes], np.int64)
        coords = np.array(
            [(n.lon, n.lat) if n.location.valid() else (math.nan, math.nan) for n in nodes],
            np.float64,
        ).reshape(-1, 2)
        self.ways[way.id] = _Way(refs, coords)
        if coast:
            self.coastline.append(way.id)
        if candidate:
            self.cut_ways.append((way.id, dict(tags)))

    def see_area(self, area: Any) -> None:
        if not area.from_way():
            self.assembled_relations.add(area.orig_id())

    def box(self, data_bounds: Box) -> Box:
        """The box the extract was cut to: the file header's, else the bounds of its nodes.

        A header box that reaches well beyond the nodes (some tools write the
        whole world's) is not where the extract was cut.
        """
        if self.header_box is None:
            return data_bounds
        margin = 0.05 * max(data_bounds[2] - data_bounds[0], data_bounds[3] - data_bounds[1])
        h, d = self.header_box, data_bounds
        beyond = max(d[0] - h[0], d[1] - h[1], h[2] - d[2], h[3] - d[3])
        return self.header_box if beyond <= margin else data_bounds

    def cut_areas(self, box: Box) -> list[CutArea]:
        """Areas osmium could not assemble because the extract's edge cut their rings."""
        clip = _BoxClip(box)
        out: list[CutArea] = []
        for way_id, tags in self.cut_ways:
            way = self.ways[way_id]
            for outer in clip.close([_oriented(way)]):
                out.append(CutArea(tags, [outer], 0))
        for rel_id, (tags, members) in self.relations.items():
            if rel_id in self.assembled_relations:
                continue
            by_role: dict[bool, list[_Way]] = {True: [], False: []}
            for ref, role in members:
                if ref in self.ways:
                    by_role[role != "inner"].append(self.ways[ref])
            outers = clip.close([_oriented(c) for c in _join(by_role[True], reverse=True)])
            holes = clip.close([_oriented(c) for c in _join(by_role[False], reverse=True)])
            out.extend(CutArea(tags, [o, *holes], len(holes)) for o in outers)
        return out

    def sea(self, box: Box) -> list[list[Ring]]:
        """The sea inside ``box`` from the coastline: rings of sea, each followed by the islands.

        Empty when the file has no coastline.
        """
        if not self.coastline:
            return []
        clip = _BoxClip(box)
        chains = _join([self.ways[i] for i in self.coastline], reverse=False)
        islands: list[Ring] = []
        seas: list[Ring] = []
        pieces: list[Ring] = []
        for chain in chains:
            ring = clip.whole_ring(chain)
            if ring is not None:
                (islands if signed_area(ring) > 0 else seas).append(ring)
                continue
            cut = clip.pieces(chain)
            if cut is None:
                return []  # a coastline that ends inside the box: which side is sea is unknown
            # Land on the left of the coastline, so the sea is on the left of it reversed.
            pieces.extend(p[::-1] for p in cut)
        if pieces:
            seas.extend(clip.walk(pieces))
        elif islands and not seas:
            seas.append(clip.corners())  # only islands: the sea is all around them
        return [[s, *islands] for s in seas]


# ---------------------------------------------------------------------- geometry
def _area(rings: Iterable[NDArray[np.float64]]) -> float:
    return sum(abs(signed_area(r)) for r in rings)


def _join(ways: Iterable[_Way], *, reverse: bool) -> list[_Way]:
    """Join ways end to end where they share an end node (reversing them too when ``reverse``)."""
    pending = list(ways)
    starts: dict[int, list[int]] = defaultdict(list)
    ends: dict[int, list[int]] = defaultdict(list)
    for i, w in enumerate(pending):
        starts[int(w.refs[0])].append(i)
        ends[int(w.refs[-1])].append(i)
    used = [False] * len(pending)

    def take(table: dict[int, list[int]], ref: int) -> _Way | None:
        for j in table.get(ref, ()):
            if not used[j]:
                used[j] = True
                return pending[j]
        return None

    chains: list[_Way] = []
    for i, w in enumerate(pending):
        if used[i]:
            continue
        used[i] = True
        parts: deque[tuple[NDArray[np.int64], NDArray[np.float64]]] = deque([(w.refs, w.coords)])
        head, tail = int(w.refs[0]), int(w.refs[-1])
        while head != tail:
            if (o := take(starts, tail)) is not None:
                parts.append((o.refs[1:], o.coords[1:]))
                tail = int(o.refs[-1])
            elif reverse and (o := take(ends, tail)) is not None:
                parts.append((o.refs[::-1][1:], o.coords[::-1][1:]))
                tail = int(o.refs[0])
            elif (o := take(ends, head)) is not None:
                parts.appendleft((o.refs[:-1], o.coords[:-1]))
                head = int(o.refs[0])
            elif reverse and (o := take(starts, head)) is not None:
                parts.appendleft((o.refs[::-1][:-1], o.coords[::-1][:-1]))
                head = int(o.refs[-1])
            else:
                break
        refs = np.concatenate([p[0] for p in parts])
        chains.append(_Way(refs, np.concatenate([p[1] for p in parts])))
    return chains


def _oriented(chain: _Way) -> _Way:
    """The chain turned so the ring it belongs to runs counter-clockwise (interior on the left).

    The orientation is that of the nodes the file holds, joined in order (the
    missing stretches replaced by straight lines).
    """
    known = chain.coords[~np.isnan(chain.coords[:, 0])]
    if len(known) >= 3 and signed_area(known) < 0:
        return _Way(chain.refs[::-1].copy(), chain.coords[::-1].copy())
    return chain


class _BoxClip:
    """Clip chains to a lon/lat box and close their pieces along its boundary."""

    def __init__(self, box: Box) -> None:
        self.x0, self.y0, self.x1, self.y1 = box
        self.kx = math.cos(math.radians((self.y0 + self.y1) / 2))  # lon -> lat-sized units
        self.w, self.h = self.x1 - self.x0, self.y1 - self.y0
        self.perimeter = 2 * (self.w + self.h)
        self.tolerance = END_TOLERANCE * min(self.w * self.kx, self.h)

    def corners(self) -> Ring:
        return np.array(
            [[self.x0, self.y0], [self.x1, self.y0], [self.x1, self.y1], [self.x0, self.y1]]
        )

    def inside(self, p: NDArray[np.float64]) -> bool:
        return bool(self.x0 <= p[0] <= self.x1 and self.y0 <= p[1] <= self.y1)

    def whole_ring(self, chain: _Way) -> Ring | None:
        """The chain as a ring when it is closed, complete and inside the box, else None."""
        if chain.refs[0] != chain.refs[-1] or np.isnan(chain.coords).any():
            return None
        ring = chain.coords[:-1]
        if len(ring) < 3 or not all(self.inside(p) for p in ring):
            return None
        return ring

    def close(self, chains: list[_Way]) -> list[Ring]:
        """Rings of the areas the chains (interior on their left) bound inside the box.

        An area is left out when one of its open ends lies far from the box's
        boundary (not a cut by the extract's edge).
        """
        rings: list[Ring] = []
        pieces: list[Ring] = []
        known = 0.0  # the area the held nodes of the cut chains span
        for chain in chains:
            ring = self.whole_ring(chain)
            if ring is not None:
                rings.append(ring)
                continue
            cut = self.pieces(chain)
            if cut is None:
                return []
            pieces.extend(cut)
            held = chain.coords[~np.isnan(chain.coords[:, 0])]
            known += abs(signed_area(held)) if len(held) >= 3 else 0.0
        if not pieces:
            return rings
        left = self.walk(pieces)
        right = self.walk([p[::-1] for p in pieces])
        # The orientation of a few held nodes (a wall along the edge) says little:
        # trust it when they span a good part of the area it puts inside, else
        # take the smaller side (most features are smaller than their extract).
        a_left, a_right = _area(left), _area(right)
        return rings + (left if known >= 0.5 * a_left or a_left <= a_right else right)

    def pieces(self, chain: _Way) -> list[Ring] | None:
        """The chain's stretches inside the box, each starting and ending on its boundary."""
        coords = chain.coords
        if chain.refs[0] == chain.refs[-1]:
            # A closed ring: start it where it leaves the file or the box, so no
            # stretch inside wraps around its first node.
            ring = coords[:-1]
            out = [i for i, p in enumerate(ring) if np.isnan(p[0]) or not self.inside(p)]
            if out:
                coords = np.r_[ring[out[0] :], ring[: out[0] + 1]]
        runs: list[NDArray[np.float64]] = []
        valid = ~np.isnan(coords[:, 0])
        start = None
        for i, ok in enumerate([*valid, False]):
            if ok and start is None:
                start = i
            elif not ok and start is not None:
                runs.append(coords[start:i])
                start = None
        pieces: list[Ring] = []
        for run in runs:
            for stretch in self._clip_polyline(run):
                ends = [self._to_boundary(stretch[0]), self._to_boundary(stretch[-1])]
                if ends[0] is None or ends[1] is None:
                    return None
                pieces.append(np.r_[[ends[0]], stretch, [ends[1]]])
        return pieces

    def _clip_polyline(self, run: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        """The parts of a polyline inside the box (Liang-Barsky on each segment)."""
        x, y = run[:, 0], run[:, 1]
        if np.all((x >= self.x0) & (x <= self.x1) & (y >= self.y0) & (y <= self.y1)):
            return [run]  # the usual case: the nodes outside are missing, not beyond the box
        if len(run) == 1:
            return []
        out: list[NDArray[np.float64]] = []
        cur: list[NDArray[np.float64]] = []
        for a, b in zip(run[:-1], run[1:], strict=True):
            clipped = self._clip_segment(a, b)
            if clipped is None:
                if cur:
                    out.append(np.array(cur))
                cur = []
                continue
            a2, b2, moved_a, moved_b = clipped
            if moved_a or not cur:
                if cur:
                    out.append(np.array(cur))
                cur = [a2]
            cur.append(b2)
            if moved_b:
                out.append(np.array(cur))
                cur = []
        if cur:
            out.append(np.array(cur))
        return out

    def _clip_segment(
        self, a: NDArray[np.float64], b: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], bool, bool] | None:
        d = b - a
        t0, t1 = 0.0, 1.0
        for p, q in (
            (-d[0], a[0] - self.x0),
            (d[0], self.x1 - a[0]),
            (-d[1], a[1] - self.y0),
            (d[1], self.y1 - a[1]),
        ):
            if p == 0:
                if q < 0:
                    return None
                continue
            t = q / p
            if p < 0:
                t0 = max(t0, t)
            else:
                t1 = min(t1, t)
        if t0 > t1:
            return None
        return a + t0 * d, a + t1 * d, t0 > 0, t1 < 1

    def _to_boundary(self, p: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The nearest point of the boundary to ``p``, None when it is too far to be an edge cut."""
        gaps = (
            (p[0] - self.x0) * self.kx,
            (self.x1 - p[0]) * self.kx,
            p[1] - self.y0,
            self.y1 - p[1],
        )
        side = int(np.argmin(gaps))
        if gaps[side] > self.tolerance:
            return None
        q = p.copy()
        if side == 0:
            q[0] = self.x0
        elif side == 1:
            q[0] = self.x1
        elif side == 2:
            q[1] = self.y0
        else:
            q[1] = self.y1
        return q

    def _along(self, p: NDArray[np.float64]) -> float:
        """How far along the boundary ``p`` lies, counter-clockwise from the lower-left corner."""
        x, y = p
        gaps = (
            abs(y - self.y0),
            abs(x - self.x1) * self.kx,
            abs(y - self.y1),
            abs(x - self.x0) * self.kx,
        )
        side = int(np.argmin(gaps))
        if side == 0:
            return float(x - self.x0)
        if side == 1:
            return float(self.w + (y - self.y0))
        if side == 2:
            return float(self.w + self.h + (self.x1 - x))
        return float(2 * self.w + self.h + (self.y1 - y))

    def walk(self, pieces: list[Ring]) -> list[Ring]:
        """Close pieces (interior on their left) into rings by walking counter-clockwise along the box."""
        corners = self.corners()
        corner_at = [0.0, self.w, self.w + self.h, 2 * self.w + self.h]
        entry = [self._along(p[0]) for p in pieces]
        exit_ = [self._along(p[-1]) for p in pieces]
        unused = list(range(len(pieces)))
        rings: list[Ring] = []
        while unused:
            first = unused.pop(0)
            parts = [pieces[first]]
            cur = first
            for _ in range(len(pieces)):
                t = exit_[cur]
                nxt = min([first, *unused], key=lambda j: (entry[j] - t) % self.perimeter)
                span = (entry[nxt] - t) % self.perimeter
                passed = sorted(
                    (c for c in range(4) if 0 < (corner_at[c] - t) % self.perimeter < span),
                    key=lambda c: (corner_at[c] - t) % self.perimeter,
                )
                if passed:
                    parts.append(corners[passed])
                if nxt == first:
                    break
                unused.remove(nxt)
                parts.append(pieces[nxt])
                cur = nxt
            ring = np.concatenate(parts)
            if len(ring) >= 3:
                rings.append(ring)
        return rings
