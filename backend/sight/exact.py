"""The brute-force line-of-sight caster: dense sampling of every eye-to-target segment.

This is the reference the sweep of :mod:`backend.sight.viewshed` is tested against.
It answers the question of :mod:`backend.sight.model` directly: for each target
cell, the segment from the adversary's eye to the target point is sampled every
``step`` cells (horizontally); a sample blocks when the surface of the cell under
it rises strictly above the segment there, the adversary's own cell and the target
cell excepted. It costs O(cells x distance / step), so it is for tests, crops
and small worlds, not for serving.

The samples are placed symmetrically about the segment's midpoint (``n`` samples
at ``t = (i + 1/2) / n``, computed as offsets from the midpoint), so that swapping
the two ends gives bit-for-bit the same sample points: with equal eye and target
heights on flat ground, A sees B exactly when B sees A.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.sight.model import Observer, SightParams, Visibility
from backend.world import World

# Samples handled per numpy batch: large enough to amortise the Python loop,
# small enough (a few tens of MB of temporaries) to stay out of swap.
_BATCH_SAMPLES = 1 << 21


def exact_cells(
    world: World,
    adversary: ArrayLike,
    cells: ArrayLike,
    eye_height: float = 1.5,
    target_height: float = 1.0,
    exclusion_radius: float = 10.0,
    *,
    step: float = 0.25,
) -> tuple[NDArray[np.bool_], NDArray[np.uint8]]:
    """Brute-force visibility and concealment of some target cells.

    Parameters
    ----------
    world : World
    adversary : [x, y]
        Metres; the adversary stands at the centre of the cell holding it.
    cells : (N, 2) int
        (row, col) target cells, all on the map.
    eye_height, target_height, exclusion_radius : float
        As in :func:`backend.sight.visibility`.
    step : float
        Sample spacing along each segment, in cells (horizontal).

    Returns
    -------
    visible : (N,) bool
    gamma : (N, G) uint8
        1 where a cell of group k beyond the exclusion radius blocks the segment.

    Examples
    --------
    >>> import numpy as np
    >>> from backend.world import World
    >>> labels = np.zeros((1, 5), np.uint8); labels[0, 2] = 1
    >>> w = World(classes=("grass", "wall"), labels=labels, groups={"wall": ("wall",)},
    ...           object_height=np.where(labels == 1, 3.0, 0.0))
    >>> vis, gamma = exact_cells(w, [0.5, 0.5], [[0, 1], [0, 4]], exclusion_radius=1.0)
    >>> vis.tolist(), gamma[:, 0].tolist()
    ([True, False], [0, 1])
    """
    params = SightParams(eye_height, target_height, exclusion_radius)
    obs = Observer.place(world, adversary, params)
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"step must be a positive number of cells; got {step!r}.")
    targets = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    h, w = world.shape
    off = (targets[:, 0] < 0) | (targets[:, 0] >= h) | (targets[:, 1] < 0) | (targets[:, 1] >= w)
    if off.any():
        r, c = targets[np.argmax(off)]
        raise ValueError(f"Target cell (row {r}, col {c}) is off the {h} x {w} map.")

    n_groups = world.n_groups
    visible = np.ones(len(targets), bool)
    gamma = np.zeros((len(targets), n_groups), np.uint8)
    if len(targets) == 0:
        return visible, gamma

    surface = world.surface.ravel()
    concealer = obs.concealer_group(world).ravel()
    target_z = obs.target_z(world)[targets[:, 0], targets[:, 1]]
    ar, ac = obs.cell
    a_flat = ar * w + ac
    b_flat = targets[:, 0] * w + targets[:, 1]

    length = np.hypot(targets[:, 0] - ar, targets[:, 1] - ac)
    n_samples = np.maximum(np.ceil(length / step).astype(np.int64), 1)
    # Batches of targets with similar sample counts, so that padding wastes little.
    order = np.argsort(n_samples, kind="stable")
    n_sorted = n_samples[order]
    start = 0
    while start < len(order):
        # The padded size of targets start..stop-1 is (stop - start) * n_sorted[stop - 1],
        # increasing in stop: take the longest run within the budget (at least one target).
        window = n_sorted[start : start + _BATCH_SAMPLES]
        padded = np.arange(1, len(window) + 1) * window
        stop = start + max(1, int(np.searchsorted(padded, _BATCH_SAMPLES, side="right")))
        n_max = int(n_sorted[stop - 1])
        idx = order[start:stop]
        vis_b, gam_b = _cast_batch(
            idx, n_samples, n_max, targets, target_z, obs.eye_z, (ar, ac), a_flat, b_flat,
            surface, concealer, w, n_groups,
        )  # fmt: skip
        visible[idx] = vis_b
        gamma[idx] = gam_b
        start = stop
    return visible, gamma


def _cast_batch(
    idx: NDArray[np.int64],
    n_samples: NDArray[np.int64],
    n_max: int,
    targets: NDArray[np.int64],
    target_z: NDArray[np.float64],
    eye_z: float,
    a_cell: tuple[int, int],
    a_flat: int,
    b_flat: NDArray[np.int64],
    surface: NDArray[np.float32],
    concealer: NDArray[np.int16],
    width: int,
    n_groups: int,
) -> tuple[NDArray[np.bool_], NDArray[np.uint8]]:
    """Cast the segments to ``targets[idx]`` with up to ``n_max`` samples each."""
    n = n_samples[idx][:, None].astype(np.float64)  # (B, 1)
    i = np.arange(n_max, dtype=np.float64)[None, :]  # (1, S)
    valid = i < n
    # Offsets from the midpoint, t - 1/2 = (2i + 1 - n) / 2n: exact negation when the ends swap.
    f = (2.0 * i + 1.0 - n) / (2.0 * n)
    br = targets[idx, 0].astype(np.float64)[:, None]
    bc = targets[idx, 1].astype(np.float64)[:, None]
    ar, ac = float(a_cell[0]), float(a_cell[1])
    rows = np.floor((ar + br) / 2.0 + f * (br - ar) + 0.5).astype(np.int64)
    cols = np.floor((ac + bc) / 2.0 + f * (bc - ac) + 0.5).astype(np.int64)
    tz = target_z[idx][:, None]
    z_line = (eye_z + tz) / 2.0 + f * (tz - eye_z)
    flat = np.where(valid, rows * width + cols, a_flat)
    blocked = (surface[flat] > z_line) & (flat != a_flat) & (flat != b_flat[idx][:, None])
    visible = ~blocked.any(axis=1)
    gamma = np.zeros((len(idx), n_groups), np.uint8)
    group = concealer[flat]
    hit_t, hit_s = np.nonzero(blocked & (group >= 0))
    gamma[hit_t, group[hit_t, hit_s]] = 1
    return visible, gamma


def exact_visibility(
    world: World,
    adversary: ArrayLike,
    eye_height: float = 1.5,
    target_height: float = 1.0,
    exclusion_radius: float = 10.0,
    *,
    step: float = 0.25,
) -> Visibility:
    """Brute-force :class:`Visibility` of every cell (slow: for tests and small worlds).

    Parameters are those of :func:`exact_cells`; the result has the same meaning as
    :func:`backend.sight.visibility`'s.
    """
    params = SightParams(eye_height, target_height, exclusion_radius)
    obs = Observer.place(world, adversary, params)
    h, w = world.shape
    rr, cc = np.mgrid[0:h, 0:w]
    cells = np.stack([rr.ravel(), cc.ravel()], axis=1)
    vis, gamma = exact_cells(
        world, adversary, cells, eye_height, target_height, exclusion_radius, step=step
    )
    return Visibility(
        visible=vis.reshape(h, w),
        gamma=gamma.reshape(h, w, world.n_groups),
        adversary=obs.point,
        eye_height=params.eye_height,
        target_height=params.target_height,
        exclusion_radius=params.exclusion_radius,
        group_names=world.group_names,
        world_fingerprint=world.fingerprint,
    )
