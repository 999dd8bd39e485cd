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
- a town is laid out on the land farthest from water: a street grid with
  sidewalks, a roundabout where the main roads meet, and blocks of fenced
  houses with doors, walled compounds, parks with benches and flower boxes,
  and parking lots; main roads run from the town to every map edge and cross
  water on bridges; roads and streets are painted with a second distance
  transform;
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
from scipy import fft as sfft
from scipy import ndimage

from backend.world.classes import DEFAULT_CLASSES, DEFAULT_GROUPS, DEFAULT_LETHAL, THESIS_CLASSES
from backend.world.model import World

MIN_SIZE = 64
MAX_SIZE = 2048

_C: dict[str, int] = {name: i for i, name in enumerate(DEFAULT_CLASSES)}
GRASS = _C["grass"]
WATER = _C["water"]
ROAD = _C["road"]
SIDEWALK = _C["sidewalk"]
_NATURAL = np.array([_C[c] for c in ("tree", "bush", "rock", "stones")])
_SAND = np.array([_C[c] for c in ("gray sand", "yellow sand", "blue sand")])
# Metres; for the odd object placed by the last-resort pass on tiny maps.
_TYPICAL_HEIGHT = {
    "tree": 7.0, "bush": 1.0, "building": 8.0, "wall": 2.5, "fence": 1.5, "pipe": 1.0,
    "pole": 6.0, "boat": 1.5, "bench": 0.8, "flower box": 0.5, "factory": 11.0, "rock": 1.5,
    "tower": 17.0, "billboard": 5.0, "door": 2.2, "vehicle": 1.7, "stones": 0.3,
}  # fmt: skip


# --------------------------------------------------------------------- fields
def _smooth_noise(
    rng: np.random.Generator, shape: tuple[int, int], wavelength: float
) -> NDArray[np.float32]:
    """(H, W) float32 zero-mean, unit-std random field with features about ``wavelength`` cells.

    Gaussian-filtered white noise, made directly in the Fourier domain: white
    noise has independent complex Gaussian Fourier coefficients, and the filter
    leaves only the low frequencies, so only those are drawn (a block of
    about (H / wavelength) x (W / wavelength) numbers) before one inverse FFT.
    The cost does not grow with the wavelength, as a spatial filter's would.
    """
    h, w = shape
    sigma = wavelength / 6.0
    # Beyond this frequency the filter is below exp(-8): those coefficients are left at zero.
    f_cut = 4.0 / (2.0 * math.pi * sigma)
    fy = sfft.fftfreq(h)
    fx = sfft.rfftfreq(w)
    ky = np.flatnonzero(np.abs(fy) <= f_cut)
    kx = np.flatnonzero(fx <= f_cut)
    gain_y = np.exp(-2.0 * math.pi**2 * sigma**2 * fy[ky] ** 2)
    gain_x = np.exp(-2.0 * math.pi**2 * sigma**2 * fx[kx] ** 2)
    block = rng.standard_normal((ky.size, kx.size, 2)).view(np.complex128)[..., 0]
    spec = np.zeros((h, fx.size), np.complex64)
    spec[np.ix_(ky, kx)] = block * (gain_y[:, None] * gain_x[None, :])
    field = sfft.irfft2(spec, s=shape).astype(np.float32, copy=False)
    field -= field.mean()
    std = float(field.std())
    if std > 0:
        field /= np.float32(std)
    return field


def _smooth_curve(
    rng: np.random.Generator, n: int, amplitude: float, knots: int
) -> NDArray[np.float64]:
    """(n,) a smooth random 1-D offset curve of about ``amplitude`` cells."""
    x = np.linspace(0.0, 1.0, n)
    k = np.linspace(0.0, 1.0, knots)
    vals = rng.normal(0.0, amplitude, knots)
    curve = np.interp(x, k, vals)
    return ndimage.gaussian_filter1d(curve, sigma=max(1.0, n / (knots * 1.5)), mode="nearest")


def _smoothstep(x: NDArray[np.float64]) -> NDArray[np.float64]:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


# --------------------------------------------------------------------- canvas
class _Canvas:
    """Labels and object heights being painted, with small rectangle/disc/line painters."""

    def __init__(self, labels: NDArray[np.uint8], height: NDArray[np.float32]) -> None:
        self.labels = labels
        self.height = height
        self.h, self.w = labels.shape

    def clip(self, r0: int, r1: int, c0: int, c1: int) -> tuple[int, int, int, int]:
        return max(r0, 0), min(r1, self.h), max(c0, 0), min(c1, self.w)

    def free(self, r0: int, r1: int, c0: int, c1: int, allowed: tuple[int, ...] = (GRASS,)) -> bool:
        """Whether the whole rectangle lies on the map and holds only ``allowed`` classes."""
        if r0 < 0 or c0 < 0 or r1 > self.h or c1 > self.w or r1 <= r0 or c1 <= c0:
            return False
        return bool(np.isin(self.labels[r0:r1, c0:c1], allowed).all())

    def rect(
        self, r0: int, r1: int, c0: int, c1: int, cls: str, h: float = 0.0,
        only: tuple[int, ...] | None = None,
    ) -> None:  # fmt: skip
        r0, r1, c0, c1 = self.clip(r0, r1, c0, c1)
        if r1 <= r0 or c1 <= c0:
            return
        lab = self.labels[r0:r1, c0:c1]
        hei = self.height[r0:r1, c0:c1]
        if only is None:
            lab[...] = _C[cls]
            hei[...] = h
        else:
            m = np.isin(lab, only)
            lab[m] = _C[cls]
            hei[m] = h

    def ring(
        self, r0: int, r1: int, c0: int, c1: int, cls: str, h: float,
        only: tuple[int, ...] | None = None,
    ) -> None:  # fmt: skip
        """A one-cell-thick rectangle outline."""
        self.rect(r0, r0 + 1, c0, c1, cls, h, only)
        self.rect(r1 - 1, r1, c0, c1, cls, h, only)
        self.rect(r0, r1, c0, c0 + 1, cls, h, only)
        self.rect(r0, r1, c1 - 1, c1, cls, h, only)

    def disc(
        self, r: float, c: float, radius: float, cls: str, h: float,
        only: tuple[int, ...] | None = None,
    ) -> None:  # fmt: skip
        r0, r1, c0, c1 = self.clip(
            int(r - radius), int(r + radius) + 2, int(c - radius), int(c + radius) + 2
        )
        if r1 <= r0 or c1 <= c0:
            return
        rr, cc = np.mgrid[r0:r1, c0:c1]
        m = (rr - r) ** 2 + (cc - c) ** 2 <= radius * radius
        if only is not None:
            m &= np.isin(self.labels[r0:r1, c0:c1], only)
        self.labels[r0:r1, c0:c1][m] = _C[cls]
        self.height[r0:r1, c0:c1][m] = h


def _line_cells(p0: tuple[float, float], p1: tuple[float, float]) -> NDArray[np.int64]:
    """(N, 2) cells on the segment from p0 to p1 (row, col), about two samples per cell."""
    n = max(2, int(2 * math.hypot(p1[0] - p0[0], p1[1] - p0[1])) + 1)
    t = np.linspace(0.0, 1.0, n)
    rc = np.stack([p0[0] + t * (p1[0] - p0[0]), p0[1] + t * (p1[1] - p0[1])], axis=1)
    return np.unique(np.rint(rc).astype(np.int64), axis=0)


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
        ``DEFAULT_CLASSES`` (the 25 thesis classes and ``road``), every one of
        the 25 present, ``DEFAULT_GROUPS`` and ``DEFAULT_LETHAL``, origin (0, 0).

    Examples
    --------
    >>> w = demo_world(seed=0, size=64)
    >>> w.shape, len(w.classes)
    ((64, 64), 26)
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
        # Street widths and block sizes in cells, by map size (small maps still get a town).
        if size < 160:
            self.hw_street, self.hw_main, self.sidewalk, self.block = 2, 2, 1, 24
        elif size < 400:
            self.hw_street, self.hw_main, self.sidewalk, self.block = 2, 3, 1, 32
        else:
            self.hw_street, self.hw_main, self.sidewalk, self.block = 3, 4, 2, 46
        self.roundabout_outer = 7 if size < 160 else 11 if size < 400 else 14

    # ----------------------------------------------------------------- steps
    def build(self, resolution: float, seed: int) -> World:
        n = self.n
        labels = np.full(self.shape, GRASS, np.uint8)
        height = np.zeros(self.shape, np.float32)
        self.cv = _Canvas(labels, height)
        self._terrain()
        self._plan_town()
        self._plan_roads()
        self._plan_factory()
        self._natural()
        self._paint_roads()
        self._town()
        self._factory()
        self._countryside()
        self._boats()
        self._clear_corners()
        self._ensure_all_classes()
        elevation = self.elevation
        bridge = labels == _C["bridge"]
        # A bridge deck stands a little above the water it crosses.
        elevation[bridge] = np.float32(self.level + 0.8)
        return World(
            classes=DEFAULT_CLASSES,
            labels=labels,
            elevation=elevation,
            object_height=height,
            groups=DEFAULT_GROUPS,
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
        relief = (2.2 * amp) * _smooth_noise(rng, self.shape, 0.7 * n)
        relief += (0.9 * amp) * _smooth_noise(rng, self.shape, 0.22 * n)
        relief += (0.2 * amp) * _smooth_noise(rng, self.shape, max(0.05 * n, 16.0))
        # Flooded hollows: the lowest few per cent of the land is under water.
        level = float(np.quantile(relief[:: max(1, n // 256), :: max(1, n // 256)], 0.07))
        self.level = level

        # A river from one edge to the opposite one: col = f(row) or row = f(col).
        rows, cols = np.ogrid[0:n, 0:n]
        centre = n * rng.uniform(0.25, 0.75) + _smooth_curve(rng, n, 0.18 * n, 6)
        slope = np.gradient(centre)
        half_w = np.clip(0.012 * n, 2.5, 14.0) * (1.0 + 0.35 * _smooth_curve(rng, n, 1.0, 5))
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
        rise = _smoothstep((d - 0.4 * hw) / (0.06 * n + 16.0)).astype(np.float32)
        z = bed + (relief - bed) * rise
        self.z = z.astype(np.float32)

    def _plan_town(self) -> None:
        """Put the town on the land farthest from water, inside the middle of the map."""
        n = self.n
        water0 = self.z < self.level
        step = max(1, n // 64)
        coarse = water0[::step, ::step]
        dist = ndimage.distance_transform_edt(~coarse)
        m = coarse.shape[0]
        lo, hi = int(0.28 * m), int(0.72 * m) + 1
        box = dist[lo:hi, lo:hi] + self.rng.uniform(0, 1.5, (hi - lo, hi - lo))
        r, c = np.unravel_index(int(np.argmax(box)), box.shape)
        self.tr = int((r + lo) * step + step // 2)
        self.tc = int((c + lo) * step + step // 2)
        nb = max(1, int(round((0.2 if n < 400 else 0.15) * n / self.block)))
        self.nb = nb
        self.town_half = nb * self.block
        # Street k (-nb..nb) of the grid lies at tr + offset[k + nb] (rows) / tc + ... (cols);
        # the inner streets are nudged so that the blocks differ in size.
        jitter = self.block // 7
        base = np.arange(-nb, nb + 1) * self.block
        self.street_r = self.tr + base + self.rng.integers(-jitter, jitter + 1, 2 * nb + 1)
        self.street_c = self.tc + base + self.rng.integers(-jitter, jitter + 1, 2 * nb + 1)
        for arr, mid in ((self.street_r, self.tr), (self.street_c, self.tc)):
            arr[nb] = mid
            arr[0], arr[-1] = mid - self.town_half, mid + self.town_half
        # Which blocks are built: all of the inner half, fewer towards the edge, so that the
        # town's outline is ragged. Block (a, b) lies between streets a, a+1 and b, b+1.
        k = np.arange(-nb, nb) + 0.5
        ring = np.maximum(np.abs(k)[:, None], np.abs(k)[None, :]) / nb
        self.active = (self.rng.uniform(size=ring.shape) < np.clip(1.7 - 1.2 * ring, 0.3, 1.0)) | (
            ring <= 0.5
        )
        self.town_zone = np.zeros(self.shape, bool)
        pad = self.hw_main + self.sidewalk + 1
        for a, b in np.argwhere(self.active):
            r0, r1 = self.street_r[a] - pad, self.street_r[a + 1] + pad + 1
            c0, c1 = self.street_c[b] - pad, self.street_c[b + 1] + pad + 1
            self.town_zone[max(r0, 0) : max(r1, 0), max(c0, 0) : max(c1, 0)] = True

        # Distance (cells) from land to the nearest water, and where that water is. Levelling
        # the town below only moves land that stays above the water level, so water is final.
        self.water = water0
        self.d_water, self.near_water = ndimage.distance_transform_edt(~water0, return_indices=True)
        # Level the town: blend the land toward a flat plateau above the water, fading out
        # near the shore so that the banks keep their gentle slope.
        rows, cols = np.ogrid[0:n, 0:n]
        t = self.town_half + 3 * self.hw_main
        dr = np.maximum(np.abs(rows - self.tr) - t, 0)
        dc = np.maximum(np.abs(cols - self.tc) - t, 0)
        blend = np.exp(-((np.hypot(dr, dc) / (0.06 * n + 8)) ** 2))
        blend *= _smoothstep(self.d_water / (0.05 * n + 12.0))
        z = self.z
        r0, r1 = max(self.tr - t, 0), min(self.tr + t, n)
        c0, c1 = max(self.tc - t, 0), min(self.tc + t, n)
        patch = z[r0:r1, c0:c1]
        land = patch[patch >= self.level]
        target = max(float(land.mean()) if land.size else self.level, self.level + 1.2)
        b32 = blend.astype(np.float32)
        lifted = z * (1 - b32) + np.float32(target) * b32
        self.z = np.where(water0, z, np.maximum(lifted, self.level)).astype(np.float32)
        self.elevation = np.where(water0, np.float32(self.level), self.z).astype(np.float32)

    def _plan_roads(self) -> None:
        """Centre lines of the main roads (town to every edge) and the town's street grid."""
        n, rng = self.n, self.rng
        tr, tc, half = self.tr, self.tc, self.town_half
        # (cells, half width, whether it has sidewalks): main roads get them in town only.
        self.centre_lines: list[tuple[NDArray[np.int64], int, bool]] = []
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
            ramp = _smoothstep((t - half - 2 * self.hw_main) / (0.15 * n))
            offset = _smooth_curve(rng, k, 0.07 * n, 5) * ramp
            offset -= offset[0]
            r = tr + dr * t + (dc != 0) * offset
            c = tc + dc * t + (dr != 0) * offset
            pts = np.stack([r, c], axis=1)
            self.main_samples.append(pts)
            self.centre_lines.append((np.rint(pts).astype(np.int64), self.hw_main, True))
        # Town streets: each side of every built block (street k runs between blocks k-1 and k).
        nb2, act = 2 * self.nb, self.active
        sr_, sc_ = self.street_r, self.street_c
        for k in range(nb2 + 1):
            if k == self.nb:
                continue  # the main roads
            segments = []
            for a in range(nb2):
                if (k > 0 and act[k - 1, a]) or (k < nb2 and act[k, a]):
                    segments.append(_line_cells((sr_[k], sc_[a]), (sr_[k], sc_[a + 1])))
                if (k > 0 and act[a, k - 1]) or (k < nb2 and act[a, k]):
                    segments.append(_line_cells((sr_[a], sc_[k]), (sr_[a + 1], sc_[k])))
            if not segments:
                continue
            line = np.concatenate(segments)
            # Town streets stop at the water; only the main roads have bridges.
            line = line[(line >= 0).all(axis=1) & (line < n).all(axis=1)]
            self.centre_lines.append(
                (line[~self.water[line[:, 0], line[:, 1]]], self.hw_street, True)
            )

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
            town = self.town_half + self.block // 2 + max(span_r, span_c) / 2
            if abs(rc - self.tr) < town and abs(cc - self.tc) < town:
                continue
            dmain = np.min(np.hypot(main[:, 0] - rc, main[:, 1] - cc))
            if dmain < max(span_r, span_c) / 2 + self.hw_main + 3:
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
        self.centre_lines.append((_line_cells(gate, target), self.hw_street, False))

    def _natural(self) -> None:
        """Sand shores, stones, then trees, bushes and rocks as discs (one distance transform)."""
        n, rng, cv = self.n, self.rng, self.cv
        lab = cv.labels
        lab[self.water] = WATER
        shore_noise = _smooth_noise(rng, self.shape, 0.08 * n)
        shore_w = np.clip(1.5 + 1.8 * (shore_noise + 1.0) * (1 + n / 1024), 0.5, 10)
        sand = ~self.water & (self.d_water <= shore_w)
        kind = _smooth_noise(rng, self.shape, 0.12 * n)
        wet = _smooth_noise(rng, self.shape, 0.1 * n)
        lab[sand & (kind >= 0.0)] = _C["yellow sand"]
        lab[sand & (kind < 0.0)] = _C["gray sand"]
        lab[sand & (self.d_water <= 2.0) & (wet > -0.3)] = _C["blue sand"]

        rockiness = _smooth_noise(rng, self.shape, 0.2 * n)
        grit = _smooth_noise(rng, self.shape, 14.0)
        stones = (rockiness > 0.6) & (grit > 1.5) & np.isin(lab, (GRASS, *_SAND))
        lab[stones] = _C["stones"]
        cv.height[stones] = 0.3

        forest = _smooth_noise(rng, self.shape, 0.16 * n)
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
            | ((kinds == 2) & np.isin(ground, (GRASS, *_SAND)))
        )
        # Nothing wild inside the town; parks get their own trees.
        keep &= ~self.town_zone[ir, ic]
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
        natural_ok = (lab == GRASS) | (np.isin(lab, _SAND) & (k == 2)) | (lab == _C["stones"])
        paint = inside & natural_ok
        cls_of_kind = np.array([_C["tree"], _C["bush"], _C["rock"]], np.uint8)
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
        walk_img &= self.town_zone
        dist, (nr, nc) = ndimage.distance_transform_edt(hw_img == 0, return_indices=True)
        width = hw_img[nr, nc]
        has_walk = walk_img[nr, nc]
        del nr, nc
        road = dist <= width
        self.road_dist = dist
        rows, cols = np.ogrid[0:n, 0:n]
        walk = has_walk & ~road & (dist <= width + self.sidewalk) & ~self.water
        lab[walk] = SIDEWALK
        cv.height[walk] = 0.0
        on_water = road & self.water
        lab[road] = ROAD
        lab[on_water] = _C["bridge"]
        cv.height[road] = 0.0

        # The roundabout where the main roads meet: a ring around a planted island.
        outer = self.roundabout_outer
        inner = outer - 2 * self.hw_main - 1
        d = np.hypot(rows - self.tr, cols - self.tc)
        near = d < outer + self.sidewalk + 0.5
        lab[near & (d >= outer)] = SIDEWALK
        lab[(d >= inner) & (d < outer)] = _C["roundabout"]
        lab[d < inner] = GRASS
        cv.height[near] = 0.0
        ang = np.arctan2(rows - self.tr, cols - self.tc)
        boxes = (d >= inner - 1.6) & (d < inner - 0.4) & (np.cos(4 * ang) > 0.3)
        lab[boxes] = _C["flower box"]
        cv.height[boxes] = 0.5

    def _town(self) -> None:
        """Blocks between the streets: houses, walled compounds, parks, parking lots; poles."""
        cv, rng = self.cv, self.rng
        lab = cv.labels
        nb = self.nb
        sr_, sc_ = self.street_r, self.street_c
        # Clear the wild things inside the town (sand beaches stay).
        wild = self.town_zone & np.isin(lab, _NATURAL)
        lab[wild] = GRASS
        cv.height[wild] = 0.0

        blocks = []
        for i in range(-nb, nb):
            for j in range(-nb, nb):
                if not self.active[i + nb, j + nb]:
                    continue
                e_top = (self.hw_main if i == 0 else self.hw_street) + self.sidewalk + 2
                e_bot = (self.hw_main if i == -1 else self.hw_street) + self.sidewalk + 2
                e_left = (self.hw_main if j == 0 else self.hw_street) + self.sidewalk + 2
                e_right = (self.hw_main if j == -1 else self.hw_street) + self.sidewalk + 2
                if i in (-1, 0) and j in (-1, 0):
                    # The four blocks around the roundabout give it room at their corner.
                    clear = math.ceil((self.roundabout_outer + self.sidewalk + 2) / math.sqrt(2))
                    e_top, e_bot = (
                        (max(e_top, clear), e_bot) if i == 0 else (e_top, max(e_bot, clear))
                    )
                    e_left, e_right = (
                        (max(e_left, clear), e_right) if j == 0 else (e_left, max(e_right, clear))
                    )
                r0, r1 = int(sr_[i + nb]) + e_top, int(sr_[i + nb + 1]) - e_bot + 1
                c0, c1 = int(sc_[j + nb]) + e_left, int(sc_[j + nb + 1]) - e_right + 1
                ring = max(abs(i + 0.5), abs(j + 0.5)) / nb
                blocks.append((ring + rng.uniform(0, 0.3), (r0, r1, c0, c1), ring))
        blocks.sort(key=lambda x: x[0])
        guaranteed = ["walled", "houses", "park", "houses", "parking"]
        for k, (_, rect, ring) in enumerate(blocks):
            if k < len(guaranteed):
                kind = guaranteed[k]
            else:
                weights = np.array([0.55, 0.14, 0.12, 0.05, 0.08 + 0.4 * max(0.0, ring - 0.6)])
                kind = str(
                    rng.choice(
                        ["houses", "walled", "park", "parking", "empty"], p=weights / weights.sum()
                    )
                )
            getattr(self, f"_block_{kind}")(rect)

        # Street lamps at the corners of the crossings, on the sidewalk's outer edge.
        for i in range(-nb, nb + 1):
            for j in range(-nb, nb + 1):
                off = (
                    self.hw_main + self.sidewalk
                    if (i == 0 or j == 0)
                    else self.hw_street + self.sidewalk
                )
                sr, sc = rng.choice([-1, 1], 2)
                r, c = int(sr_[i + nb]) + sr * off, int(sc_[j + nb]) + sc * off
                if 0 <= r < self.n and 0 <= c < self.n and lab[r, c] == SIDEWALK:
                    cv.rect(r, r + 1, c, c + 1, "pole", 5.0)
        # Parked cars along the curbs.
        for i in range(-nb, nb + 1):
            for j in range(-nb, nb):
                if rng.uniform() < 0.45:
                    hw = self.hw_main if i == 0 else self.hw_street
                    r = int(sr_[i + nb]) + (hw - 1 if rng.uniform() < 0.5 else -hw)
                    span = int(sc_[j + nb + 1] - sc_[j + nb])
                    c = int(sc_[j + nb]) + int(rng.integers(hw + 6, max(hw + 7, span - hw - 9)))
                    if cv.free(r, r + 2, c, c + 4, (ROAD,)):
                        cv.rect(r, r + 2, c, c + 4, "vehicle", float(rng.uniform(1.4, 2.0)))

    def _house(self, r0: int, r1: int, c0: int, c1: int, facing: str) -> None:
        """A fenced lot with a house whose door and the fence's gate face the street."""
        cv, rng = self.cv, self.rng
        if r1 - r0 < 9 or c1 - c0 < 9 or not cv.free(r0, r1, c0, c1):
            return
        front = int(rng.integers(2, 4))
        br0, br1, bc0, bc1 = r0 + 2, r1 - 2, c0 + 2, c1 - 2
        if facing == "N":
            br0 += front
        elif facing == "S":
            br1 -= front
        elif facing == "W":
            bc0 += front
        else:
            bc1 -= front
        # Not every house fills its lot.
        if br1 - br0 > 6 and rng.uniform() < 0.5:
            br1 -= int(rng.integers(0, (br1 - br0) // 3 + 1)) if facing != "S" else 0
        if bc1 - bc0 > 6 and rng.uniform() < 0.5:
            bc1 -= int(rng.integers(0, (bc1 - bc0) // 3 + 1)) if facing != "E" else 0
        if br1 - br0 < 3 or bc1 - bc0 < 3:
            return
        cv.ring(r0, r1, c0, c1, "fence", 1.5)
        cv.rect(br0, br1, bc0, bc1, "building", float(rng.uniform(6.0, 12.0)))
        if facing in ("N", "S"):
            dc = int(rng.integers(bc0 + 1, max(bc0 + 2, bc1 - 2)))
            dr = br0 if facing == "N" else br1 - 1
            cv.rect(dr, dr + 1, dc, dc + 2, "door", 2.2)
            gr = r0 if facing == "N" else r1 - 1
            cv.rect(gr, gr + 1, dc - 1, dc + 3, "grass")
            if rng.uniform() < 0.6:
                fr = (br0 - 1) if facing == "N" else br1
                cv.rect(fr, fr + 1, dc + 3, dc + 6, "flower box", 0.5, only=(GRASS,))
        else:
            dr = int(rng.integers(br0 + 1, max(br0 + 2, br1 - 2)))
            dc = bc0 if facing == "W" else bc1 - 1
            cv.rect(dr, dr + 2, dc, dc + 1, "door", 2.2)
            gc = c0 if facing == "W" else c1 - 1
            cv.rect(dr - 1, dr + 3, gc, gc + 1, "grass")
            if rng.uniform() < 0.6:
                fc = (bc0 - 1) if facing == "W" else bc1
                cv.rect(dr + 3, dr + 6, fc, fc + 1, "flower box", 0.5, only=(GRASS,))
        # The gap of the gate is also a gap in the lot's fence; a second gate at the back.
        if rng.uniform() < 0.5:
            mid_r, mid_c = (r0 + r1) // 2, (c0 + c1) // 2
            if facing in ("N", "S"):
                gr = r1 - 1 if facing == "N" else r0
                cv.rect(gr, gr + 1, mid_c - 1, mid_c + 2, "grass")
            else:
                gc = c1 - 1 if facing == "W" else c0
                cv.rect(mid_r - 1, mid_r + 2, gc, gc + 1, "grass")

    def _block_houses(self, rect: tuple[int, int, int, int]) -> None:
        r0, r1, c0, c1 = rect
        lots: list[tuple[tuple[int, int, int, int], tuple[str, ...]]]
        if min(r1 - r0, c1 - c0) >= 22:
            rm, cm = (r0 + r1) // 2, (c0 + c1) // 2
            lots = [
                ((r0, rm - 1, c0, cm - 1), ("N", "W")),
                ((r0, rm - 1, cm + 1, c1), ("N", "E")),
                ((rm + 1, r1, c0, cm - 1), ("S", "W")),
                ((rm + 1, r1, cm + 1, c1), ("S", "E")),
            ]
        else:
            lots = [((r0, r1, c0, c1), ("N", "S", "W", "E"))]
        for lot, sides in lots:
            self._house(*lot, facing=str(self.rng.choice(sides)))

    def _block_walled(self, rect: tuple[int, int, int, int]) -> None:
        """A compound: a wall with two wide gates around one large building."""
        cv, rng = self.cv, self.rng
        r0, r1, c0, c1 = rect
        if r1 - r0 < 12 or c1 - c0 < 12 or not cv.free(r0, r1, c0, c1):
            return
        cv.ring(r0, r1, c0, c1, "wall", 2.5)
        mr, mc = (r0 + r1) // 2, (c0 + c1) // 2
        sides = rng.permutation(4)[:2]
        for s in sides:
            if s == 0:
                cv.rect(r0, r0 + 1, mc - 2, mc + 2, "grass")
            elif s == 1:
                cv.rect(r1 - 1, r1, mc - 2, mc + 2, "grass")
            elif s == 2:
                cv.rect(mr - 2, mr + 2, c0, c0 + 1, "grass")
            else:
                cv.rect(mr - 2, mr + 2, c1 - 1, c1, "grass")
        m = max(3, (min(r1 - r0, c1 - c0)) // 5)
        br0, br1, bc0, bc1 = r0 + m, r1 - m, c0 + m, c1 - m
        cv.rect(br0, br1, bc0, bc1, "building", float(rng.uniform(8.0, 12.0)))
        s = int(sides[0])
        if s == 0:
            cv.rect(br0, br0 + 1, mc - 1, mc + 1, "door", 2.4)
        elif s == 1:
            cv.rect(br1 - 1, br1, mc - 1, mc + 1, "door", 2.4)
        elif s == 2:
            cv.rect(mr - 1, mr + 1, bc0, bc0 + 1, "door", 2.4)
        else:
            cv.rect(mr - 1, mr + 1, bc1 - 1, bc1, "door", 2.4)
        if m >= 4 and rng.uniform() < 0.7:
            cv.rect(r0 + 1, r0 + 3, c0 + 2, c0 + 6, "vehicle", 1.6, only=(GRASS,))

    def _block_park(self, rect: tuple[int, int, int, int]) -> None:
        """Lawn, crossing paths, trees, benches, flower boxes and a lamp."""
        cv, rng = self.cv, self.rng
        r0, r1, c0, c1 = rect
        if r1 - r0 < 8 or c1 - c0 < 8:
            return
        mr, mc = (r0 + r1) // 2, (c0 + c1) // 2
        cv.rect(mr - 1, mr + 1, c0, c1, "sidewalk", only=(GRASS,))
        cv.rect(r0, r1, mc - 1, mc + 1, "sidewalk", only=(GRASS,))
        n_trees = max(2, (r1 - r0) * (c1 - c0) // 45)
        for _ in range(n_trees):
            r = rng.uniform(r0 + 2, r1 - 2)
            c = rng.uniform(c0 + 2, c1 - 2)
            if abs(r - mr) < 4 or abs(c - mc) < 4:
                continue
            cv.disc(
                r,
                c,
                float(rng.uniform(1.5, 3.0)),
                "tree",
                float(rng.uniform(5.0, 10.0)),
                only=(GRASS,),
            )
        for dr, dc in ((-3, -4), (2, 3), (-3, 3), (2, -4)):
            if rng.uniform() < 0.7:
                cv.rect(mr + dr, mr + dr + 1, mc + dc, mc + dc + 2, "bench", 0.8, only=(GRASS,))
        cv.rect(mr - 3, mr - 2, mc - 3, mc - 2, "flower box", 0.5, only=(GRASS,))
        cv.rect(mr + 2, mr + 3, mc + 2, mc + 3, "flower box", 0.5, only=(GRASS,))
        cv.rect(mr + 2, mr + 3, mc - 3, mc - 2, "pole", 4.5, only=(GRASS,))

    def _block_parking(self, rect: tuple[int, int, int, int]) -> None:
        """An asphalt lot with rows of parked vehicles and a drive aisle between them."""
        cv, rng = self.cv, self.rng
        r0, r1, c0, c1 = rect
        if r1 - r0 < 12 or c1 - c0 < 8:
            return
        cv.rect(r0, r1, c0, c1, "road", only=(GRASS,))
        for row0 in (r0 + 1, r1 - 5):
            for c in range(c0 + 1, c1 - 2, 3):
                if rng.uniform() < 0.6 and cv.free(row0, row0 + 4, c, c + 2, (ROAD,)):
                    cv.rect(row0, row0 + 4, c, c + 2, "vehicle", float(rng.uniform(1.4, 2.0)))

    def _block_empty(self, rect: tuple[int, int, int, int]) -> None:
        """A vacant lot gone wild: grass, bushes and a tree or two."""
        cv, rng = self.cv, self.rng
        r0, r1, c0, c1 = rect
        area = max(1, (r1 - r0) * (c1 - c0))
        for _ in range(max(1, area // 90)):
            cv.disc(rng.uniform(r0, r1), rng.uniform(c0, c1), float(rng.uniform(0.8, 1.6)),
                    "bush", float(rng.uniform(0.8, 1.4)), only=(GRASS,))  # fmt: skip
        for _ in range(area // 250):
            cv.disc(rng.uniform(r0 + 2, r1 - 2), rng.uniform(c0 + 2, c1 - 2),
                    float(rng.uniform(1.8, 3.0)), "tree", float(rng.uniform(5.0, 10.0)),
                    only=(GRASS, _C["bush"]))  # fmt: skip

    def _factory(self) -> None:
        """The industrial site: a fenced paved yard, the factory, a tower and a pipe to the water."""
        cv, rng = self.cv, self.rng
        fh, fw, yard = self.factory_size
        r0, c0 = self.factory_at
        r1, c1 = r0 + fh + 2 * yard + 2, c0 + fw + 2 * yard + 2
        cv.rect(r0, r1, c0, c1, "road", only=(GRASS, *_NATURAL, *_SAND))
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
        cells = _line_cells((sr + 1, sc), (float(wr), float(wc)))
        ok = np.isin(cv.labels[cells[:, 0], cells[:, 1]], (GRASS, ROAD, *_SAND, *_NATURAL))
        ok &= ~self.town_zone[cells[:, 0], cells[:, 1]]
        ok &= self.road_dist[cells[:, 0], cells[:, 1]] > self.hw_main + 1
        c = cells[ok]
        cv.labels[c[:, 0], c[:, 1]] = _C["pipe"]
        cv.height[c[:, 0], c[:, 1]] = 1.0
        # Short pipes between the factory and the tower.
        cv.rect(fr0 - 1, fr0, fc0 + fw - 4, fc0 + fw, "pipe", 1.0, only=(ROAD,))

    def _countryside(self) -> None:
        """Fenced pastures, billboards and poles along the main roads, abandoned vehicles."""
        n, cv, rng = self.n, self.cv, self.rng
        lab = cv.labels
        t = self.town_half + self.block // 2
        for _ in range(max(2, n * n // 90_000)):
            h = int(rng.integers(max(10, n // 24), max(11, n // 10)))
            w = int(rng.integers(max(10, n // 24), max(11, n // 10)))
            r0 = int(rng.integers(2, max(3, n - h - 2)))
            c0 = int(rng.integers(2, max(3, n - w - 2)))
            r1, c1 = r0 + h, c0 + w
            if (
                abs((r0 + r1) / 2 - self.tr) < t + h / 2
                and abs((c0 + c1) / 2 - self.tc) < t + w / 2
            ):
                continue
            region = lab[r0:r1, c0:c1]
            if (region == GRASS).mean() < 0.6:
                continue
            cv.ring(r0, r1, c0, c1, "fence", 1.4, only=(GRASS, _C["bush"]))
            # Two wide gates on opposite sides.
            mr, mc = (r0 + r1) // 2, (c0 + c1) // 2
            cv.rect(r0, r0 + 1, mc - 3, mc + 3, "grass", only=(_C["fence"],))
            cv.rect(r1 - 1, r1, mc - 3, mc + 3, "grass", only=(_C["fence"],))
            cv.rect(mr - 3, mr + 3, c0, c0 + 1, "grass", only=(_C["fence"],))

        # Along the main roads, outside the town: poles, billboards, stranded vehicles.
        off = self.hw_main + 2
        n_boards = max(1, n // 320)
        for d, pts in enumerate(self.main_samples):
            along = np.hypot(pts[:, 0] - self.tr, pts[:, 1] - self.tc)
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
                if cv.free(pr, pr + 1, pc, pc + 1, (GRASS, *_SAND)):
                    cv.rect(pr, pr + 1, pc, pc + 1, "pole", 7.0)
            for i in rng.choice(outside, size=min(n_boards, outside.size), replace=False):
                r, c = int(round(pts[i, 0])), int(round(pts[i, 1]))
                o = off + 2
                if vertical:
                    rr, cc = r - 3, c - side * o
                    if cv.free(rr, rr + 6, cc, cc + 1, (GRASS, *_SAND, *_NATURAL)):
                        cv.rect(rr, rr + 6, cc, cc + 1, "billboard", 5.0)
                else:
                    rr, cc = r - side * o, c - 3
                    if cv.free(rr, rr + 1, cc, cc + 6, (GRASS, *_SAND, *_NATURAL)):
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
            if self.road_dist[r, c] < self.hw_main + 6:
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
            if present[_C[name]]:
                continue
            h = _TYPICAL_HEIGHT.get(name, 0.0)
            if name == "door" and present[_C["building"]]:
                building = lab == _C["building"]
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
        lethal = np.array([_C[c] for c in DEFAULT_LETHAL])
        for r0, c0 in ((0, 0), (0, n - 4), (n - 4, 0), (n - 4, n - 4)):
            sl = (slice(r0, r0 + 4), slice(c0, c0 + 4))
            m = np.isin(cv.labels[sl], lethal)
            cv.labels[sl][m] = GRASS
            cv.height[sl][m] = 0.0
