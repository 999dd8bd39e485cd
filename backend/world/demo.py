"""The built-in demo world: a flooded-grounds-like landscape, deterministic from a seed.

The thesis trained and tested in Unity's 1280 m x 1280 m "Flooded Grounds" scene
(section 4.1): water, trees, buildings, sand, stones, rocks, walls, fences,
boats, pipes and other man-made objects on nearly flat ground. :func:`demo_world`
builds a world of that kind, with all 25 of the thesis's classes, so that
everything in Stealthnav runs without any data.

How it is made (all vectorised, a few full-grid passes):

- smooth random fields (white noise low-passed in the Fourier domain) give the
  relief, where forests, bushes, rocks and sand types go;
- a meandering river is carved into the relief; water is whatever lies below
  the water level (the river and flooded hollows), its surface flat;
- shores within a few cells of the water are sand: wet blue sand at the edge,
  gray or yellow sand behind;
- trees, bushes and rocks are discs around random centres, all painted with one
  distance transform (each cell takes its nearest centre);
- a town is laid out on the land farthest from water
  (:mod:`backend.world.town`: a street grid with sidewalks, a roundabout where
  the main roads meet, blocks of fenced houses with doors, walled compounds,
  parks with benches and flower boxes, and parking lots); main roads run from
  the town to every map edge and cross water on bridges; roads and streets are
  painted with a second distance transform;
- an industrial site (factory, tower, a pipe to the water), fenced pastures,
  billboards and poles along the roads, boats on the water and a few vehicles.

Every wall, fence and yard has gaps, and water is passable (costly, not lethal),
so a robot can drive from any corner to any other. The layout is in cells and
depends on ``(seed, size)`` only; ``resolution`` sets the metres per cell.
Heights are in metres: trees 5-10, buildings 6-12, walls 2.5, fences 1.5,
bushes about 1, the tower 15-20.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from backend.world.canvas import (
    GRASS,
    NATURAL,
    ROAD,
    SAND,
    SIDEWALK,
    WATER,
    C,
    Canvas,
    line_cells,
    smooth_curve,
    smooth_noise,
    smoothstep,
)
from backend.world.classes import (
    DEFAULT_CLASSES,
    DEFAULT_GROUPS,
    DEFAULT_LETHAL,
    THESIS_CLASSES,
    present_groups,
)
from backend.world.model import World
from backend.world.town import CentreLine, Town

MIN_SIZE = 64
MAX_SIZE = 2048

# Metres; for the odd object placed by the last-resort pass on tiny maps.
_TYPICAL_HEIGHT = {
    "tree": 7.0, "bush": 1.0, "building": 8.0, "wall": 2.5, "fence": 1.5, "pipe": 1.0,
    "pole": 6.0, "boat": 1.5, "bench": 0.8, "flower box": 0.5, "factory": 11.0, "rock": 1.5,
    "tower": 17.0, "billboard": 5.0, "door": 2.2, "vehicle": 1.7, "stones": 0.3,
}  # fmt: skip


# --------------------------------------------------------------------- the world
def demo_world(seed: int = 0, size: int = 256, resolution: float = 1.0) -> World:
    """The built-in flooded-grounds-like demo world of ``size`` x ``size`` cells.

    Parameters
    ----------
    seed
        Any integer; the same ``(seed, size)`` always gives the same world.
    size
        Cells a side, 64..2048.
    resolution
        Metres per cell (the layout is in cells; heights are in metres).

    Returns
    -------
    World
        ``DEFAULT_CLASSES`` (the 25 thesis classes, then ``road`` and the
        classes of real maps), every one of the 25 present, the
        ``DEFAULT_GROUPS`` it has cells of (all but ``rail``) and
        ``DEFAULT_LETHAL``, origin (0, 0).

    Examples
    --------
    >>> w = demo_world(seed=0, size=64)
    >>> w.shape, len(w.classes)
    ((64, 64), 29)
    """
    if isinstance(size, bool) or not isinstance(size, int | np.integer):
        raise ValueError(f"The demo world size must be an integer number of cells; got {size!r}.")
    size = int(size)
    if not MIN_SIZE <= size <= MAX_SIZE:
        raise ValueError(
            f"The demo world size must be {MIN_SIZE}..{MAX_SIZE} cells a side; got {size}."
        )
    if not np.isfinite(resolution) or resolution <= 0:
        raise ValueError(
            f"The resolution must be a positive number of metres per cell; got {resolution}."
        )
    rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, size, 7]))
    return _Builder(rng, size).build(float(resolution), int(seed))


class _Builder:
    """One run of the demo generator; the steps share the fields they build."""

    def __init__(self, rng: np.random.Generator, size: int) -> None:
        self.rng = rng
        self.n = size
        self.shape = (size, size)
        self.town = Town(rng, size)

    # ----------------------------------------------------------------- steps
    def build(self, resolution: float, seed: int) -> World:
        n = self.n
        labels = np.full(self.shape, GRASS, np.uint8)
        height = np.zeros(self.shape, np.float32)
        self.cv = Canvas(labels, height)
        self._terrain()
        self._plan_town()
        self._plan_roads()
        self._plan_factory()
        self._natural()
        self._paint_roads()
        self.town.build(self.cv)
        self._factory()
        self._countryside()
        self._boats()
        self._clear_corners()
        self._ensure_all_classes()
        elevation = self.elevation
        bridge = labels == C["bridge"]
        # A bridge deck stands a little above the water it crosses.
        elevation[bridge] = np.float32(self.level + 0.8)
        return World(
            classes=DEFAULT_CLASSES,
            labels=labels,
            elevation=elevation,
            object_height=height,
            groups=present_groups(DEFAULT_GROUPS, DEFAULT_CLASSES, labels),
            lethal=DEFAULT_LETHAL,
            resolution=resolution,
            origin=(0.0, 0.0),
            name=f"demo-{seed}-{n}",
        )

    def _terrain(self) -> None:
        """Relief, the river and flooded hollows, their shores."""
        n, rng = self.n, self.rng
        # A few metres of relief; gentler on small maps, whose hills are narrower.
        amp = float(np.clip(n / 1024, 0.25, 1.0) ** 0.6)
        relief = (2.2 * amp) * smooth_noise(rng, self.shape, 0.7 * n)
        relief += (0.9 * amp) * smooth_noise(rng, self.shape, 0.22 * n)
        relief += (0.2 * amp) * smooth_noise(rng, self.shape, max(0.05 * n, 16.0))
        # Flooded hollows: the lowest few per cent of the land is under water.
        level = float(np.quantile(relief[:: max(1, n // 256), :: max(1, n // 256)], 0.07))
        self.level = level

        # A river from one edge to the opposite one: col = f(row) or row = f(col).
        rows, cols = np.ogrid[0:n, 0:n]
        centre = n * rng.uniform(0.25, 0.75) + smooth_curve(rng, n, 0.18 * n, 6)
        slope = np.gradient(centre)
        half_w = np.clip(0.012 * n, 2.5, 14.0) * (1.0 + 0.35 * smooth_curve(rng, n, 1.0, 5))
        transpose = bool(rng.integers(2))
        if transpose:
            d = np.abs(cols - centre[rows]) / np.sqrt(1.0 + slope[rows] ** 2)
            hw = half_w[rows]
        else:
            d = np.abs(rows - centre[cols]) / np.sqrt(1.0 + slope[cols] ** 2)
            hw = half_w[cols]
        # The river bed, then banks that rise back to the relief over a wide flood plain,
        # so the shores stay gentle however high the land around.
        bed = np.float32(level - 0.3)
        rise = smoothstep((d - 0.4 * hw) / (0.06 * n + 16.0)).astype(np.float32)
        z = bed + (relief - bed) * rise
        self.z = z.astype(np.float32)

    def _plan_town(self) -> None:
        """Place the town, measure the distance to water, and level the town's ground."""
        water0 = self.z < self.level
        self.town.place(water0)
        # Distance (cells) from land to the nearest water, and where that water is.
        self.water = water0
        self.d_water, self.near_water = ndimage.distance_transform_edt(~water0, return_indices=True)
        self.z = self.town.level(self.z, self.level, water0, self.d_water)
        self.elevation = np.where(water0, np.float32(self.level), self.z).astype(np.float32)

    def _plan_roads(self) -> None:
        """Centre lines of the main roads (town to every edge) and the town's street grid."""
        n, rng = self.n, self.rng
        tr, tc, half = self.town.tr, self.town.tc, self.town.town_half
        # (cells, half width, whether it has sidewalks): main roads get them in town only.
        self.centre_lines: list[CentreLine] = []
        self.main_samples: list[NDArray[np.float64]] = []
        for direction in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            dr, dc = direction
            length = (
                (n - (tr if dr > 0 else tc if dc > 0 else 0))
                if (dr > 0 or dc > 0)
                else (tr if dr < 0 else tc)
            )
            length += 4
            k = max(4, int(2 * length))
            t = np.linspace(0.0, length, k)
            ramp = smoothstep((t - half - 2 * self.town.hw_main) / (0.15 * n))
            offset = smooth_curve(rng, k, 0.07 * n, 5) * ramp
            offset -= offset[0]
            r = tr + dr * t + (dc != 0) * offset
            c = tc + dc * t + (dr != 0) * offset
            pts = np.stack([r, c], axis=1)
            self.main_samples.append(pts)
            self.centre_lines.append((np.rint(pts).astype(np.int64), self.town.hw_main, True))
        self.centre_lines.extend(self.town.streets(self.water))

    def _plan_factory(self) -> None:
        """Pick an industrial site on land, away from the town and roads, near water."""
        n, rng = self.n, self.rng
        fh = int(np.clip(0.028 * n, 7, 36))
        fw = int(np.clip(0.04 * n, 9, 52))
        yard = max(3, fh // 3)
        self.factory_size = (fh, fw, yard)
        span_r, span_c = fh + 2 * yard + 2, fw + 2 * yard + 2
        main = np.concatenate(self.main_samples)
        best, best_score = None, -np.inf
        for _ in range(160):
            r0 = int(rng.integers(4, max(5, n - span_r - 4)))
            c0 = int(rng.integers(4, max(5, n - span_c - 4)))
            r1, c1 = r0 + span_r, c0 + span_c
            if r1 >= n - 3 or c1 >= n - 3:
                continue
            rc, cc = (r0 + r1) / 2, (c0 + c1) / 2
            if self.water[r0:r1, c0:c1].any():
                continue
            town = self.town.town_half + self.town.block // 2 + max(span_r, span_c) / 2
            if abs(rc - self.town.tr) < town and abs(cc - self.town.tc) < town:
                continue
            dmain = np.min(np.hypot(main[:, 0] - rc, main[:, 1] - cc))
            if dmain < max(span_r, span_c) / 2 + self.town.hw_main + 3:
                continue
            dw = float(self.d_water[int(rc), int(cc)])
            score = -abs(dw - (max(span_r, span_c) + 0.04 * n)) - 0.2 * dmain + rng.uniform(0, 3)
            if score > best_score:
                best, best_score = (r0, c0), score
        if best is None:
            best = (4, 4)  # tiny maps: the top-left corner area is always there
        self.factory_at = best
        r0, c0 = best
        # An access road from the yard gate to the nearest main road.
        gate = (r0 + span_r // 2, c0 + span_c // 2)
        i = int(np.argmin(np.hypot(main[:, 0] - gate[0], main[:, 1] - gate[1])))
        target = (float(main[i, 0]), float(main[i, 1]))
        self.centre_lines.append((line_cells(gate, target), self.town.hw_street, False))

    def _natural(self) -> None:
        """Sand shores, stones, then trees, bushes and rocks as discs (one distance transform)."""
        n, rng, cv = self.n, self.rng, self.cv
        lab = cv.labels
        lab[self.water] = WATER
        shore_noise = smooth_noise(rng, self.shape, 0.08 * n)
        shore_w = np.clip(1.5 + 1.8 * (shore_noise + 1.0) * (1 + n / 1024), 0.5, 10)
        sand = ~self.water & (self.d_water <= shore_w)
        kind = smooth_noise(rng, self.shape, 0.12 * n)
        wet = smooth_noise(rng, self.shape, 0.1 * n)
        lab[sand & (kind >= 0.0)] = C["yellow sand"]
        lab[sand & (kind < 0.0)] = C["gray sand"]
        lab[sand & (self.d_water <= 2.0) & (wet > -0.3)] = C["blue sand"]

        rockiness = smooth_noise(rng, self.shape, 0.2 * n)
        grit = smooth_noise(rng, self.shape, 14.0)
        stones = (rockiness > 0.6) & (grit > 1.5) & np.isin(lab, (GRASS, *SAND))
        lab[stones] = C["stones"]
        cv.height[stones] = 0.3

        forest = smooth_noise(rng, self.shape, 0.16 * n)
        count = n * n // 7
        pr = rng.uniform(0, n, count)
        pc = rng.uniform(0, n, count)
        ir, ic = pr.astype(np.int64), pc.astype(np.int64)
        f = forest[ir, ic]
        rk = rockiness[ir, ic]
        p_tree = np.clip((f - 0.15) / 0.7, 0, 1) * 0.55
        p_bush = 0.18 * np.exp(-(((f - 0.05) / 0.35) ** 2)) + 0.006
        p_rock = np.clip((rk - 0.9) / 0.8, 0, 1) * 0.12 + 0.0015
        u = rng.uniform(0, 1, count)
        kinds = np.full(count, -1, np.int64)
        kinds[u < p_tree + p_bush + p_rock] = 2
        kinds[u < p_tree + p_bush] = 1
        kinds[u < p_tree] = 0
        ground = lab[ir, ic]
        on_grass = ground == GRASS
        keep = (
            ((kinds == 0) & on_grass)
            | ((kinds == 1) & on_grass)
            | ((kinds == 2) & np.isin(ground, (GRASS, *SAND)))
        )
        # Nothing wild inside the town; parks get their own trees.
        keep &= ~self.town.zone[ir, ic]
        kinds, ir, ic = kinds[keep], ir[keep], ic[keep]
        m = kinds.size
        radius = np.where(
            kinds == 0,
            rng.uniform(1.6, 3.4, m),
            np.where(kinds == 1, rng.uniform(0.8, 1.8, m), rng.uniform(0.7, 2.2, m)),
        )
        tall = np.where(
            kinds == 0,
            rng.uniform(5.0, 10.0, m),
            np.where(kinds == 1, rng.uniform(0.8, 1.4, m), rng.uniform(0.8, 2.5, m)),
        )
        if m == 0:
            return
        index = np.zeros(self.shape, np.int32)
        index[ir, ic] = np.arange(1, m + 1, dtype=np.int32)
        dist, (nr, nc) = ndimage.distance_transform_edt(index == 0, return_indices=True)
        nearest = index[nr, nc] - 1
        del nr, nc
        inside = dist <= radius[nearest]
        k = kinds[nearest]
        natural_ok = (lab == GRASS) | (np.isin(lab, SAND) & (k == 2)) | (lab == C["stones"])
        paint = inside & natural_ok
        cls_of_kind = np.array([C["tree"], C["bush"], C["rock"]], np.uint8)
        lab[paint] = cls_of_kind[k[paint]]
        # Crowns and boulders are domed: highest at their centre.
        frac = dist[paint] / np.maximum(radius[nearest[paint]], 1e-6)
        dome = 1.0 - np.array([0.12, 0.15, 0.4])[k[paint]] * frac**2
        cv.height[paint] = np.maximum(
            tall[nearest[paint]] * dome, np.where(k[paint] == 0, 5.0, 0.3)
        )

    def _paint_roads(self) -> None:
        """Roads, streets, sidewalks, bridges, and the roundabout."""
        n, cv = self.n, self.cv
        lab = cv.labels
        hw_img = np.zeros(self.shape, np.float32)
        walk_img = np.zeros(self.shape, bool)
        for cells, hw, walks in self.centre_lines:
            ok = (cells[:, 0] >= 0) & (cells[:, 0] < n) & (cells[:, 1] >= 0) & (cells[:, 1] < n)
            c = cells[ok]
            np.maximum.at(hw_img, (c[:, 0], c[:, 1]), np.float32(hw))
            if walks:
                walk_img[c[:, 0], c[:, 1]] = True
        walk_img &= self.town.zone
        dist, (nr, nc) = ndimage.distance_transform_edt(hw_img == 0, return_indices=True)
        width = hw_img[nr, nc]
        has_walk = walk_img[nr, nc]
        del nr, nc
        road = dist <= width
        self.road_dist = dist
        walk = has_walk & ~road & (dist <= width + self.town.sidewalk) & ~self.water
        lab[walk] = SIDEWALK
        cv.height[walk] = 0.0
        on_water = road & self.water
        lab[road] = ROAD
        lab[on_water] = C["bridge"]
        cv.height[road] = 0.0

        self.town.paint_roundabout(cv)

    def _factory(self) -> None:
        """The industrial site: a fenced paved yard, the factory, a tower and a pipe to the water."""
        cv, rng = self.cv, self.rng
        fh, fw, yard = self.factory_size
        r0, c0 = self.factory_at
        r1, c1 = r0 + fh + 2 * yard + 2, c0 + fw + 2 * yard + 2
        cv.rect(r0, r1, c0, c1, "road", only=(GRASS, *NATURAL, *SAND))
        cv.height[r0:r1, c0:c1][cv.labels[r0:r1, c0:c1] == ROAD] = 0.0
        cv.ring(r0, r1, c0, c1, "fence", 1.8)
        # Gates on all four sides: the access road comes in on one of them.
        mr, mc = (r0 + r1) // 2, (c0 + c1) // 2
        g = max(2, yard // 2 + 1)
        cv.rect(r0, r0 + 1, mc - g, mc + g, "road")
        cv.rect(r1 - 1, r1, mc - g, mc + g, "road")
        cv.rect(mr - g, mr + g, c0, c0 + 1, "road")
        cv.rect(mr - g, mr + g, c1 - 1, c1, "road")
        fr0, fc0 = r0 + 1 + yard, c0 + 1 + yard
        cv.rect(fr0, fr0 + fh, fc0, fc0 + fw, "factory", float(rng.uniform(10.0, 14.0)))
        tower_r = 1.5 if self.n < 160 else 3.0
        tr, tc = r0 + 1 + yard / 2, c1 - 1 - yard / 2
        cv.disc(tr, tc, tower_r, "tower", float(rng.uniform(15.0, 20.0)))
        # The outflow pipe: from the factory wall to the nearest water, over open ground only.
        sr, sc = fr0 + fh - 1, fc0 + fw // 3
        wr, wc = self.near_water[0][sr, sc], self.near_water[1][sr, sc]
        length = math.hypot(wr - sr, wc - sc)
        if length > 0.3 * self.n:
            wr, wc = sr + (wr - sr) * 0.3 * self.n / length, sc + (wc - sc) * 0.3 * self.n / length
        cells = line_cells((sr + 1, sc), (float(wr), float(wc)))
        ok = np.isin(cv.labels[cells[:, 0], cells[:, 1]], (GRASS, ROAD, *SAND, *NATURAL))
        ok &= ~self.town.zone[cells[:, 0], cells[:, 1]]
        ok &= self.road_dist[cells[:, 0], cells[:, 1]] > self.town.hw_main + 1
        c = cells[ok]
        cv.labels[c[:, 0], c[:, 1]] = C["pipe"]
        cv.height[c[:, 0], c[:, 1]] = 1.0
        # Short pipes between the factory and the tower.
        cv.rect(fr0 - 1, fr0, fc0 + fw - 4, fc0 + fw, "pipe", 1.0, only=(ROAD,))

    def _countryside(self) -> None:
        """Fenced pastures, billboards and poles along the main roads, abandoned vehicles."""
        n, cv, rng = self.n, self.cv, self.rng
        lab = cv.labels
        t = self.town.town_half + self.town.block // 2
        for _ in range(max(2, n * n // 90_000)):
            h = int(rng.integers(max(10, n // 24), max(11, n // 10)))
            w = int(rng.integers(max(10, n // 24), max(11, n // 10)))
            r0 = int(rng.integers(2, max(3, n - h - 2)))
            c0 = int(rng.integers(2, max(3, n - w - 2)))
            r1, c1 = r0 + h, c0 + w
            if (
                abs((r0 + r1) / 2 - self.town.tr) < t + h / 2
                and abs((c0 + c1) / 2 - self.town.tc) < t + w / 2
            ):
                continue
            region = lab[r0:r1, c0:c1]
            if (region == GRASS).mean() < 0.6:
                continue
            cv.ring(r0, r1, c0, c1, "fence", 1.4, only=(GRASS, C["bush"]))
            # Two wide gates on opposite sides.
            mr, mc = (r0 + r1) // 2, (c0 + c1) // 2
            cv.rect(r0, r0 + 1, mc - 3, mc + 3, "grass", only=(C["fence"],))
            cv.rect(r1 - 1, r1, mc - 3, mc + 3, "grass", only=(C["fence"],))
            cv.rect(mr - 3, mr + 3, c0, c0 + 1, "grass", only=(C["fence"],))

        # Along the main roads, outside the town: poles, billboards, stranded vehicles.
        off = self.town.hw_main + 2
        n_boards = max(1, n // 320)
        for d, pts in enumerate(self.main_samples):
            along = np.hypot(pts[:, 0] - self.town.tr, pts[:, 1] - self.town.tc)
            outside = np.flatnonzero(
                (along > t + 6)
                & (pts[:, 0] > 2)
                & (pts[:, 0] < n - 3)
                & (pts[:, 1] > 2)
                & (pts[:, 1] < n - 3)
            )
            if outside.size == 0:
                continue
            vertical = d >= 2  # the third and fourth main roads run north-south
            side = 1 if d % 2 else -1
            for i in outside[:: max(6, n // 16)]:
                r, c = int(round(pts[i, 0])), int(round(pts[i, 1]))
                pr, pc = (r, c + side * off) if vertical else (r + side * off, c)
                if cv.free(pr, pr + 1, pc, pc + 1, (GRASS, *SAND)):
                    cv.rect(pr, pr + 1, pc, pc + 1, "pole", 7.0)
            for i in rng.choice(outside, size=min(n_boards, outside.size), replace=False):
                r, c = int(round(pts[i, 0])), int(round(pts[i, 1]))
                o = off + 2
                if vertical:
                    rr, cc = r - 3, c - side * o
                    if cv.free(rr, rr + 6, cc, cc + 1, (GRASS, *SAND, *NATURAL)):
                        cv.rect(rr, rr + 6, cc, cc + 1, "billboard", 5.0)
                else:
                    rr, cc = r - side * o, c - 3
                    if cv.free(rr, rr + 1, cc, cc + 6, (GRASS, *SAND, *NATURAL)):
                        cv.rect(rr, rr + 1, cc, cc + 6, "billboard", 5.0)
            if rng.uniform() < 0.7:
                i = int(rng.choice(outside))
                r, c = int(round(pts[i, 0])), int(round(pts[i, 1]))
                if vertical:
                    if cv.free(r, r + 4, c + 1, c + 3, (ROAD,)):
                        cv.rect(r, r + 4, c + 1, c + 3, "vehicle", 1.8)
                elif cv.free(r + 1, r + 3, c, c + 4, (ROAD,)):
                    cv.rect(r + 1, r + 3, c, c + 4, "vehicle", 1.8)

    def _boats(self) -> None:
        """Boats moored on the water a few cells off the shore, away from bridges."""
        n, cv, rng = self.n, self.cv, self.rng
        want = max(2, n * n // 120_000)
        water_cells = np.flatnonzero(self.water.ravel())
        if water_cells.size == 0:
            return
        placed = 0
        for _ in range(60 * want):
            if placed >= want:
                break
            r, c = divmod(int(water_cells[int(rng.integers(water_cells.size))]), n)
            if self.road_dist[r, c] < self.town.hw_main + 6:
                continue
            h, w = (2, 5) if rng.uniform() < 0.5 else (5, 2)
            # Open water one cell around the hull, and land within a few cells (moored).
            near = self.water[max(r - 6, 0) : r + h + 6, max(c - 6, 0) : c + w + 6]
            if near.all() and placed < want - 1:
                continue
            if cv.free(r - 1, r + h + 1, c - 1, c + w + 1, (WATER,)):
                cv.rect(r, r + h, c, c + w, "boat", 1.5)
                placed += 1

    def _ensure_all_classes(self) -> None:
        """On the smallest maps some sparse class may have found no room: put one on open ground.

        A missing door goes into the wall of a building; anything else becomes a
        2 x 2 patch on grass (boats and bridges on water), away from the border.
        """
        cv, rng, n = self.cv, self.rng, self.n
        lab = cv.labels
        present = np.bincount(lab.ravel(), minlength=len(DEFAULT_CLASSES)) > 0
        for name in THESIS_CLASSES:
            if present[C[name]]:
                continue
            h = _TYPICAL_HEIGHT.get(name, 0.0)
            if name == "door" and present[C["building"]]:
                building = lab == C["building"]
                edge = building & ~ndimage.binary_erosion(building)
                r, c = np.argwhere(edge)[int(rng.integers(int(edge.sum())))]
                cv.rect(int(r), int(r) + 1, int(c), int(c) + 1, name, h)
                continue
            ground = WATER if name in ("boat", "bridge") else GRASS
            inner = np.zeros(self.shape, bool)
            inner[6 : n - 8, 6 : n - 8] = True
            cells = np.flatnonzero((inner & (lab == ground)).ravel())
            if cells.size == 0:
                cells = np.flatnonzero(inner.ravel())
            for _ in range(200):
                r, c = divmod(int(cells[int(rng.integers(cells.size))]), n)
                if cv.free(r, r + 2, c, c + 2, (ground,)):
                    break
            cv.rect(r, r + 2, c, c + 2, name, h)

    def _clear_corners(self) -> None:
        """Keep the four corners drivable: missions start and end there."""
        cv, n = self.cv, self.n
        lethal = np.array([C[c] for c in DEFAULT_LETHAL])
        for r0, c0 in ((0, 0), (0, n - 4), (n - 4, 0), (n - 4, n - 4)):
            sl = (slice(r0, r0 + 4), slice(c0, c0 + 4))
            m = np.isin(cv.labels[sl], lethal)
            cv.labels[sl][m] = GRASS
            cv.height[sl][m] = 0.0
