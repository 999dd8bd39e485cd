"""The whole-map line-of-sight sweep: visibility and concealment features in O(cells x groups).

This is Franklin and Ray's R2 viewshed ("Higher isn't necessarily better:
visibility algorithms and experiments", 1994), adapted to a 2.5D block world
(each cell a column of its surface height) and to concealment by group:

- rays run from the adversary's cell centre to the centre of every border cell;
  each ray steps one cell at a time along its major axis (slopes in [-1, 1]);
- every cell a ray crosses is visited exactly (up to two per column), and its
  blocking *elevation angle* as seen from the eye is taken where it is largest
  over the cell's chord: at the near edge when its top is above the eye, at the
  far edge otherwise. So along one ray the test "some cell before this one rises
  above the sight line" is exact;
- a running maximum of that angle, overall and per concealer group (cells beyond
  the exclusion radius only), decides at each step whether the ray's cell is seen
  and which groups hide it: the target at the cell centre is hidden when its
  angle ``(target_z - eye_z) / distance`` is below the running maximum;
- each cell is crossed by one or more rays (near the adversary by many). It takes
  the verdict, visible and per group, of the ray passing nearest its centre (at
  its column or row centre line): that ray's line deviates least from the exact
  eye-to-centre segment. This is the ray-combination rule that agrees best with
  the brute-force caster of :mod:`backend.sight.exact`. The rule "visible only if
  every ray through it says visible" (logical AND; with OR for gamma) was
  measured too: it is conservative, hiding cells that are seen just past a corner,
  and disagrees with the exact answer about twice to three times as often
  (see ``tests/sight/test_accuracy.py`` and ``benchmarks/RESULTS.md``). Taking
  both fields from one ray keeps them consistent: ``gamma[s, k] = 1`` implies
  "not visible", as in the exact answer.

All rays of one of the four cones (major axis +col, -col, +row, -row) are
processed together, in numpy batches of rays x steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.sight.cache import DEFAULT_CACHE, VisibilityCache, cache_key
from backend.sight.model import Observer, SightParams, Visibility
from backend.world import World

# Rays per numpy batch: keeps the (rays x 2 x steps) temporaries within a few MB.
_RAYS_PER_BATCH = 256
# A crossing closer than this (in cells) to a column edge is a corner touch, not a chord.
_CORNER = 1e-9


@dataclass(frozen=True)
class _Terrain:
    """What every ray of one sweep reads (flat per-cell arrays)."""

    surface: NDArray[np.float64]
    concealer: NDArray[np.int16]
    """Group of each cell as a concealer, -1 inside the exclusion radius or in no group."""
    target_angle: NDArray[np.float32]
    """(target_z - eye_z) / horizontal distance; -inf at the adversary."""
    eye_z: float
    resolution: float
    present: tuple[int, ...]
    """Groups that have at least one concealer cell."""


@dataclass(frozen=True)
class _Cone:
    """The rays whose major step is ``sign`` along the column (``col_major``) or row axis.

    In the cone's frame a cell is (minor offset e, major step k >= |e|) from the adversary.
    """

    h: int
    w: int
    ar: int
    ac: int
    col_major: bool
    sign: int

    @property
    def extent(self) -> tuple[int, int, int]:
        """(steps to the far border, cells on the negative minor side, on the positive one)."""
        if self.col_major:
            n = (self.w - 1 - self.ac) if self.sign > 0 else self.ac
            return n, self.ar, self.h - 1 - self.ar
        n = (self.h - 1 - self.ar) if self.sign > 0 else self.ar
        return n, self.ac, self.w - 1 - self.ac

    def flat(self, minor: NDArray[Any], k: NDArray[Any]) -> NDArray[np.int64]:
        """Flat cell index of (minor offset, major step); -1 off the map."""
        m = minor.astype(np.int64)
        s = (self.sign * k).astype(np.int64)
        r, c = (self.ar + m, self.ac + s) if self.col_major else (self.ar + s, self.ac + m)
        on = (r >= 0) & (r < self.h) & (c >= 0) & (c < self.w)
        return np.where(on, r * self.w + c, -1)

    def rays(self) -> NDArray[np.int64]:
        """(R, 2) [minor offset, major length] of the rays to the cone's border cells, by slope.

        In slope order the lengths change monotonically, so consecutive batches pad little.
        """
        n, lo, hi = self.extent
        if n <= 0:
            return np.zeros((0, 2), np.int64)
        far = np.arange(-min(lo, n), min(hi, n) + 1)
        ends = [np.stack([far, np.full_like(far, n)], axis=1)]
        # Rays to the two side borders that are reached before the far border.
        for minor in (-lo, hi):
            if minor == 0:
                continue  # the side border is the adversary's own line: the far ray covers it
            major = np.arange(max(abs(minor), 1), n)
            ends.append(np.stack([np.full_like(major, minor), major], axis=1))
        rays = np.concatenate(ends).astype(np.int64)
        return rays[np.argsort(rays[:, 0] / rays[:, 1], kind="stable")]

    def nearest_rays(
        self, rays: NDArray[np.int64]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        """For every cell of the cone: its flat index, the ray passing nearest its centre, the step.

        The rays reaching step k are exactly those with slopes between the cone's extreme
        slopes at k, and every cell of the map at step k lies between them, so the two rays
        bracketing the cell's own slope both reach it; the nearer of the two is taken.
        """
        n, lo, hi = self.extent
        k = np.arange(1, n + 1)[None, :]
        e = np.arange(-min(lo, n), min(hi, n) + 1)[:, None]
        inside = np.abs(e) <= k
        ee = np.broadcast_to(e, inside.shape)[inside]
        kk = np.broadcast_to(k, inside.shape)[inside]
        slopes = rays[:, 0] / rays[:, 1]
        want = ee / kk
        if len(rays) > 1:
            upper = np.clip(np.searchsorted(slopes, want), 1, len(rays) - 1)
        else:
            upper = np.zeros_like(ee)
        lower = np.maximum(upper - 1, 0)
        ray = np.where(np.abs(slopes[upper] - want) < np.abs(slopes[lower] - want), upper, lower)
        return self.flat(ee, kk), ray, kk - 1


def sweep(
    world: World, obs: Observer, rule: Literal["nearest", "every"] = "nearest"
) -> tuple[NDArray[np.bool_], NDArray[np.uint8]]:
    """Visibility and concealment of every cell from ``obs``.

    Parameters
    ----------
    world : World
    obs : Observer
        The placed adversary (:meth:`Observer.place`).
    rule : {"nearest", "every"}
        How the rays crossing a cell decide it: the ray nearest its centre (the default,
        the more accurate), or "visible only if every ray says so, concealed by a group if
        any ray says so" (kept to measure the two against each other).

    Returns
    -------
    visible : (H, W) bool
    gamma : (H, W, G) uint8
    """
    h, w = world.shape
    n_groups = world.n_groups
    ar, ac = obs.cell
    concealer = obs.concealer_group(world).ravel()
    rows = np.arange(h, dtype=np.float64)[:, None] - ar
    cols = np.arange(w, dtype=np.float64)[None, :] - ac
    dist = np.hypot(rows, cols) * world.resolution
    dist[ar, ac] = np.inf
    target_angle = ((obs.target_z(world) - obs.eye_z) / dist).ravel().astype(np.float32)
    target_angle[ar * w + ac] = -np.inf
    terrain = _Terrain(
        surface=world.surface.astype(np.float64).ravel(),
        concealer=concealer,
        target_angle=target_angle,
        eye_z=obs.eye_z,
        resolution=world.resolution,
        present=tuple(g for g in range(n_groups) if (concealer == g).any()),
    )

    hidden = np.zeros(h * w, bool)
    gamma = np.zeros((n_groups, h * w), np.uint8)
    for col_major, sign in ((True, 1), (True, -1), (False, 1), (False, -1)):
        cone = _Cone(h, w, ar, ac, col_major, sign)
        rays = cone.rays()
        if len(rays) == 0:
            continue
        n = int(rays[:, 1].max())
        blocked = np.zeros((len(rays), n), bool)
        concealed = np.zeros((n_groups, len(rays), n), bool)
        under = np.full((len(rays), n), -1, np.int64)
        for i in range(0, len(rays), _RAYS_PER_BATCH):
            batch = rays[i : i + _RAYS_PER_BATCH]
            rows_of = slice(i, i + len(batch))
            m = int(batch[:, 1].max())
            under[rows_of, :m], blocked[rows_of, :m], hits = _cast_rays(cone, batch, terrain)
            for g, hit in hits.items():
                concealed[g, rows_of, :m] = hit
        if rule == "nearest":
            # Every cell of the cone takes the verdict of the ray passing nearest its centre.
            flat, ray, step = cone.nearest_rays(rays)
            hidden[flat] = blocked[ray, step]
            gamma[:, flat] = concealed[:, ray, step]
        else:
            hidden[under[blocked]] = True
            for g in terrain.present:
                gamma[g, under[concealed[g]]] = 1
    visible = ~hidden.reshape(h, w)
    return visible, np.ascontiguousarray(np.moveaxis(gamma.reshape(n_groups, h, w), 0, -1))


def _cast_rays(
    cone: _Cone, rays: NDArray[np.int64], terrain: _Terrain
) -> tuple[NDArray[np.int64], NDArray[np.bool_], dict[int, NDArray[np.bool_]]]:
    """Walk a batch of rays of one cone.

    Parameters
    ----------
    cone : _Cone
    rays : (R, 2) int64
        [minor offset, major length] of each ray's end.
    terrain : _Terrain

    Returns
    -------
    under : (R, n) int64
        Flat index of the cell under the ray's centre line at each step; -1 beyond its end.
    blocked : (R, n) bool
        At step k, whether the ray says the cell under its centre line is hidden
        (False beyond the ray's end).
    concealed : {group: (R, n) bool}
        The same for "this group conceals that cell" (groups with no concealer left out).
    """
    n_rays, n = len(rays), int(rays[:, 1].max())
    slope = (rays[:, 0] / rays[:, 1]).astype(np.float64)[:, None]  # (R, 1), in [-1, 1]
    k = np.arange(1, n + 1, dtype=np.float64)[None, :]  # (1, n) major steps
    in_ray = k <= rays[:, 1][:, None]

    # Minor offsets (cells) where the ray enters, crosses the centre line of, and leaves column k.
    minor_in = np.floor((k - 0.5) * slope + 0.5)
    minor_out = np.floor((k + 0.5) * slope + 0.5)
    minor_mid = np.floor(k * slope + 0.5)
    crosses = minor_in != minor_out
    # Major position of the crossing between the two cells of the column (|slope| <= 1: at most two).
    safe = np.where(slope == 0.0, 1.0, slope)
    u_cross = np.where(crosses, (minor_in + 0.5 * np.sign(slope)) / safe, k + 0.5)
    valid_a = in_ray & (u_cross > k - 0.5 + _CORNER)
    valid_b = in_ray & crosses & (u_cross < k + 0.5 - _CORNER)

    metres = np.sqrt(1.0 + slope * slope) * terrain.resolution  # horizontal metres per step
    ang_a, grp_a = _blocking_angle(
        cone, terrain, minor_in, k, valid_a, (k - 0.5) * metres, u_cross * metres
    )
    ang_b, grp_b = _blocking_angle(
        cone, terrain, minor_out, k, valid_b, u_cross * metres, (k + 0.5) * metres
    )
    # Cells in ray order: column 1 part a, column 1 part b, column 2 part a, ...
    angle = np.stack([ang_a, ang_b], axis=2).reshape(n_rays, 2 * n)
    group = np.stack([grp_a, grp_b], axis=2).reshape(n_rays, 2 * n)

    # The step's centre-line cell is part a or part b of its column; what may block it is
    # everything before that entry in ray order. With a -inf column in front of the running
    # maxima, that is column 2 (k - 1) + part of them.
    part = (minor_mid != minor_in).astype(np.int64)
    prior_at = (np.arange(n_rays)[:, None] * (2 * n + 1) + 2 * np.arange(n)[None, :] + part).ravel()
    under = np.where(in_ray, cone.flat(minor_mid, k), -1)
    target = terrain.target_angle[np.maximum(under, 0)]
    running = np.empty((n_rays, 2 * n + 1), np.float32)
    running[:, 0] = -np.inf

    def blocked_before(angles: NDArray[np.float32]) -> NDArray[np.bool_]:
        np.maximum.accumulate(angles, axis=1, out=running[:, 1:])
        prior = running.ravel()[prior_at].reshape(n_rays, n)
        return np.asarray((prior > target) & in_ray)

    blocked = blocked_before(angle)
    concealed: dict[int, NDArray[np.bool_]] = {}
    if blocked.any():
        masked = np.empty_like(angle)
        for g in terrain.present:
            np.copyto(masked, angle)
            masked[group != g] = -np.inf
            concealed[g] = blocked_before(masked)
    return under, blocked, concealed


def _blocking_angle(
    cone: _Cone,
    terrain: _Terrain,
    minor: NDArray[np.float64],
    k: NDArray[np.float64],
    valid: NDArray[np.bool_],
    d_near: NDArray[np.float64],
    d_far: NDArray[np.float64],
) -> tuple[NDArray[np.float32], NDArray[np.int16]]:
    """Largest elevation angle (rise / metres) of crossed cells' tops over their chords, and groups.

    ``(z - eye) / d`` is largest at the near edge of the chord when the top is above the
    eye and at the far edge when it is below; invalid or off-map entries get -inf (group -1).
    """
    flat = cone.flat(minor, k)
    valid = valid & (flat >= 0)
    flat = np.where(valid, flat, 0)
    rise = terrain.surface[flat] - terrain.eye_z
    d = np.where(rise > 0, d_near, d_far)
    angle = np.where(valid, rise / d, -np.inf).astype(np.float32)
    group = np.where(valid, terrain.concealer[flat], -1).astype(np.int16)
    return angle, group


def visibility(
    world: World,
    adversary: ArrayLike,
    eye_height: float = 1.5,
    target_height: float = 1.0,
    exclusion_radius: float = 10.0,
    *,
    cache: VisibilityCache | None = DEFAULT_CACHE,
) -> Visibility:
    """What an adversary standing at ``adversary`` sees of ``world``, and what hides the rest.

    Parameters
    ----------
    world : World
    adversary : [x, y]
        Metres in the map frame; the adversary stands at the centre of the cell holding it
        and looks from that cell's surface (its roof, on a building) + ``eye_height``.
    eye_height, target_height : float
        Metres above the adversary's surface and above each target cell's ground.
    exclusion_radius : float
        Metres: concealers this close to the adversary do not count in ``gamma``.
    cache : VisibilityCache or None
        Where results are kept per (world, adversary cell, parameters); None to bypass.

    Returns
    -------
    Visibility
        ``visible`` (H, W) bool and ``gamma`` (H, W, G) uint8.

    Raises
    ------
    ValueError
        If the adversary is off the map or a height or the radius is negative.

    Examples
    --------
    >>> import numpy as np
    >>> from backend.world import World
    >>> labels = np.zeros((1, 6), np.uint8); labels[0, 3] = 1
    >>> w = World(classes=("grass", "wall"), labels=labels, groups={"wall": ("wall",)},
    ...           object_height=np.where(labels == 1, 3.0, 0.0))
    >>> vis = visibility(w, [0.5, 0.5], exclusion_radius=1.0, cache=None)
    >>> vis.visible.astype(int).tolist(), vis.gamma[..., 0].tolist()
    ([[1, 1, 1, 1, 0, 0]], [[0, 0, 0, 0, 1, 1]])
    """
    params = SightParams(eye_height, target_height, exclusion_radius)
    obs = Observer.place(world, adversary, params)

    def compute() -> Visibility:
        visible, gamma = sweep(world, obs)
        return Visibility(
            visible=visible,
            gamma=gamma,
            adversary=obs.point,
            eye_height=params.eye_height,
            target_height=params.target_height,
            exclusion_radius=params.exclusion_radius,
            group_names=world.group_names,
            world_fingerprint=world.fingerprint,
        )

    if cache is None:
        return compute()
    return cache.get_or_compute(cache_key(world.fingerprint, obs.cell, params), compute)
