"""Compiled loops of the relative model's likelihood, to the last bit numpy's numbers.

The samplers (:class:`~backend.learning.belief.SamplingBelief`'s and the pooled
model's, :mod:`backend.learning.pooled`) spend most of their time on each strict
answer's log-probability at every chain: :func:`strict_rows` does
:meth:`SamplingBelief.strict_log_p`'s operations in its order, in one pass per
answer. Its exponentials and logarithm are the C library's, as numpy's are on most
processors; where numpy has vector versions of its own (which may differ in the
last bit) :data:`COMPILED_ROWS` is False and the callers keep the numpy path.

A session belief's sampler (:meth:`SamplingBelief._sample_joint`) evaluates its log target
in compiled passes between numpy's matrix products, whose sums are BLAS's and stay numpy's:
:func:`relative_points` (a point's prior and direction) before the paths' costs,
:func:`relative_target` (log costs, the likelihood of every answer, the priors) after them,
and :func:`accept_rows`. Their sums add in numpy's order (:func:`_pairwise_sum`), which
:func:`same_sums` checks, as :func:`same_libm` the exponentials: :data:`COMPILED_SAMPLER`.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

EXACT_ONE = -38.0
"""Below this exponent ``exp(e) < 2**-54``, so ``exp(e) + 1.0`` rounds to exactly 1.0."""


@numba.njit(cache=True, nogil=True, error_model="numpy")
def strict_rows(
    x: NDArray[np.float64],
    owner: NDArray[np.intp],
    beta: NDArray[np.float64],
    m: NDArray[np.float64],
    sharp: NDArray[np.float64],
    lapse: float,
    weak: bool,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """The relative model's log-probability of each strict answer (row) at each chain
    (column) into ``out`` (n, C): :meth:`SamplingBelief.strict_log_p` with a lapse in (0, 1),
    its operations in its order (the samplers' most frequent work). Row ``k``
    reads its annotator ``owner[k]``'s row of the (J, C) ``beta``, ``m`` and ``sharp``.

    The exponentials and the logarithm are most of the time: each row goes through
    them in loops of their own (independent calls, as numpy's passes make them, but on
    one row in cache and without the dozen passes over the whole array), and the
    "equal" factor's exponential is left out where it cannot move the result: below
    :data:`EXACT_ONE`, ``exp(e) + 1.0`` is 1.0 to the last bit (gathered first, so the
    loop of calls has no branch to mispredict)."""
    keep = 1.0 - lapse
    floor = 0.5 * lapse
    n, c = x.shape
    t = np.empty(c)
    e = np.zeros(c)  # without the "equal" factor, p / (0.0 + 1.0) is p itself
    live = np.empty(c, np.intp)
    for k in range(n):
        j = owner[k]
        for i in range(c):
            v = -(beta[j, i] * x[k, i])
            t[i] = 700.0 if v > 700.0 else v  # np.minimum's clip, NaN kept
            if weak:
                v = sharp[j, i] * (m[j, i] - abs(x[k, i]))
                e[i] = 700.0 if v > 700.0 else v
        for i in range(c):
            t[i] = math.exp(t[i])
        if weak:
            q = 0
            for i in range(c):
                live[q] = i
                q += 0 if e[i] < EXACT_ONE else 1
            for i in range(c):
                e[i] = 0.0 if e[i] < EXACT_ONE else e[i]
            for u in range(q):
                e[live[u]] = math.exp(e[live[u]])
        for i in range(c):
            p = 1.0 / (t[i] + 1.0)
            p = p / (e[i] + 1.0)
            p = p * keep
            out[k, i] = p + floor
        for i in range(c):
            out[k, i] = math.log(out[k, i])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _pairwise_sum(a: NDArray[np.float64], n: int) -> float:  # pragma: no cover - compiled
    """numpy's sum of the first ``n`` (at most 128) numbers of the contiguous row ``a``, in its
    order (``pairwise_sum`` of its ``add`` loop): one after another below 8, else 8
    accumulators over the blocks of 8, combined in pairs, then the rest one after another."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[0], a[1], a[2], a[3]
    r4, r5, r6, r7 = a[4], a[5], a[6], a[7]
    i = 8
    while i < n - (n % 8):
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return res


@numba.njit(cache=True, nogil=True, error_model="numpy")
def differences(
    log_cost: NDArray[np.float64],
    plus: NDArray[np.intp],
    minus: NDArray[np.intp],
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """``out[k] = log_cost[plus[k]] - log_cost[minus[k]]`` (rows of (n, C)), without the
    two gathered temporaries."""
    n, c = out.shape
    for k in range(n):
        a = plus[k]
        b = minus[k]
        for i in range(c):
            out[k, i] = log_cost[a, i] - log_cost[b, i]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def equal_rows(
    y: NDArray[np.float64],
    owner: NDArray[np.intp],
    m: NDArray[np.float64],
    sharp: NDArray[np.float64],
    lapse_log: float,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """The relative model's log-probability of each "equal" answer (row) at each chain
    into ``out`` (n, C): :meth:`SamplingBelief.equal_log_p`'s ``log_sigmoid(sharp (m -
    |y|))`` (as :func:`~backend.learning.user_model.log_sigmoid` computes it) plus
    ``lapse_log``, the lapse's factor (0.0 adds nothing: no lapse)."""
    n, c = y.shape
    for k in range(n):
        j = owner[k]
        for i in range(c):
            z = sharp[j, i] * (m[j, i] - abs(y[k, i]))
            if z < EXACT_ONE:
                v = z  # log1p(exp(z)) < 2**-54 is below half a unit in the last place of z
            else:
                lo = z if z < 0.0 or z != z else 0.0  # np.minimum(z, 0.0), NaN kept
                v = lo - math.log1p(math.exp(-abs(z)))
            if lapse_log != 0.0:
                v = v + lapse_log
            out[k, i] = v


@numba.njit(cache=True, nogil=True, error_model="numpy")
def relative_points(
    pts: NDArray[np.float64],
    r: int,
    zp: NDArray[np.float64],
    max_ratio: float,
    direction: NDArray[np.float64],
    prior: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """The relative model's prior log density and unit weights of chain points, into ``prior``
    (C,) and ``direction`` (C, r): :meth:`SamplingBelief.radial` with ``relative=True``, its
    operations in its order, from the points' first ``r`` coordinates ``z = pts[:, :r]`` and
    the matrix product ``zp = z @ prior_precision`` (numpy's, whose summation is BLAS's).

    Mirrors ``-0.5 * (zp * z).sum(axis=1)`` and :meth:`SamplingBelief.direction`:
    ``-cost / np.linalg.norm(cost, axis=-1, keepdims=True)`` with the costs
    ``1 + (max_ratio - 1) / (1 + exp(-clip(z, -50, 50)))`` (``exp(clip(z, -50, 50))`` when
    ``max_ratio`` is 0, i.e. None), the row sums in numpy's order (:func:`_pairwise_sum`
    after its reduction's initial 0.0), one row at a time in cache."""
    c = pts.shape[0]
    scale = max_ratio - 1.0
    cost = np.empty(r)
    term = np.empty(r)
    for i in range(c):
        for j in range(r):
            term[j] = zp[i, j] * pts[i, j]
        prior[i] = -0.5 * (0.0 + _pairwise_sum(term, r))
        for j in range(r):
            t = pts[i, j]
            t = -50.0 if t < -50.0 else (50.0 if t > 50.0 else t)  # np.clip, NaN kept
            if max_ratio > 0.0:
                t = 1.0 + scale / (1.0 + math.exp(-t))
            else:
                t = math.exp(t)
            cost[j] = t
            term[j] = t * t
        norm = math.sqrt(0.0 + _pairwise_sum(term, r))
        for j in range(r):
            direction[i, j] = -cost[j] / norm


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _add_row_sums(
    rows: NDArray[np.float64], out: NDArray[np.float64]
) -> None:  # pragma: no cover - compiled
    """``out += rows.sum(axis=0)`` in numpy's order: the (n, C) rows added one by one from 0.0
    into each column's sum, then the sums into ``out``."""
    n, c = rows.shape
    total = np.zeros(c)
    for a in range(n):
        for i in range(c):
            total[i] += rows[a, i]
    for i in range(c):
        out[i] += total[i]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def relative_target(
    prod: NDArray[np.float64],
    win: NDArray[np.intp],
    lose: NDArray[np.intp],
    eq_i: NDArray[np.intp],
    eq_j: NDArray[np.intp],
    pts: NDArray[np.float64],
    beta_col: int,
    delta_col: int,
    fixed_log_beta: NDArray[np.float64],
    scalars: NDArray[np.float64],
    weak: bool,
    prior: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """The relative sampler's log target of each chain (C,) into ``out``: the likelihood of the
    answers at the points' directions plus the priors, ``prior`` (C,) being
    :func:`relative_points`' and ``prod`` (K', C) the matrix product
    ``Evidence.rows @ direction.T`` (numpy's). A chain's log rationality is column
    ``beta_col`` of ``pts`` (``fixed_log_beta`` when it is -1), its log margin column
    ``delta_col`` (the configured margin when -1).

    Mirrors, operation for operation: :meth:`SamplingBelief.margins` (the log costs
    ``log(max(-prod, min_cost))`` gathered into the strict answers' ``x`` and the "equal"
    answers' ``y``), :meth:`SamplingBelief.relative_scales`, :meth:`_loglik_relative` with a
    positive lapse (the strict answers by :func:`strict_rows` itself; "equal" answers by
    :meth:`SamplingBelief.equal_log_p`'s ``log_sigmoid`` and the lapse's factor),
    :meth:`SamplingBelief._scalar_prior` and the sum ``prior + (loglik + scalar prior)``;
    the sums over answers row by row from 0.0, as numpy's ``sum(axis=0)``.

    ``scalars``: the lapse, the configured margin, the "equal" sharpness, the smallest
    cost, ``n_equal * log1p(-lapse)``, then (log, prior spread) of the rationality's and
    the margin's priors (a spread of 0: not inferred)."""
    lapse, delta, sharpness, min_cost, equal_lapse = (
        scalars[0], scalars[1], scalars[2], scalars[3], scalars[4]
    )  # fmt: skip
    lb0, sd_b, ld0, sd_d = scalars[5], scalars[6], scalars[7], scalars[8]
    k, c = prod.shape
    log_cost = np.empty((k, c))
    for a in range(k):
        for i in range(c):
            t = -prod[a, i]
            log_cost[a, i] = math.log(min_cost if t < min_cost else t)  # np.maximum, NaN kept
    beta = np.empty((1, c))
    m = np.empty((1, c))
    sharp = np.empty((1, c))
    for i in range(c):
        beta[0, i] = math.exp(pts[i, beta_col] if beta_col >= 0 else fixed_log_beta[i])
        m[0, i] = math.exp(pts[i, delta_col]) if delta_col >= 0 else delta
        sharp[0, i] = sharpness / m[0, i] if weak else 0.0
    for i in range(c):
        out[i] = 0.0
    n = win.shape[0]
    if n:
        x = np.empty((n, c))
        differences(log_cost, lose, win, x)
        rows = np.empty((n, c))
        strict_rows(x, np.zeros(n, np.intp), beta, m, sharp, lapse, weak, rows)
        _add_row_sums(rows, out)
    n = eq_i.shape[0]
    if n:
        y = np.empty((n, c))
        differences(log_cost, eq_j, eq_i, y)
        rows = np.empty((n, c))
        equal_rows(y, np.zeros(n, np.intp), m, sharp, 0.0, rows)  # the lapse's factor below
        _add_row_sums(rows, out)
        if lapse > 0:
            for i in range(c):
                out[i] += equal_lapse
    for i in range(c):
        s = 0.0
        if sd_b > 0.0:
            d = (pts[i, beta_col] - lb0) / sd_b
            s = s - 0.5 * (d * d)
        if sd_d > 0.0:
            d = (pts[i, delta_col] - ld0) / sd_d
            s = s - 0.5 * (d * d)
        out[i] = prior[i] + (out[i] + s)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def accept_rows(
    u: NDArray[np.float64],
    ll_prop: NDArray[np.float64],
    ll: NDArray[np.float64],
    prop: NDArray[np.float64],
    v: NDArray[np.float64],
) -> int:  # pragma: no cover - compiled
    """The Metropolis-Hastings step of :meth:`SamplingBelief._sample_joint`: where
    ``log(u) < ll_prop - ll`` the chain takes its proposal's row of ``prop`` and ``ll_prop``
    (in place in ``v`` and ``ll``); returns how many did."""
    n_acc = 0
    for i in range(u.shape[0]):
        if math.log(u[i]) < ll_prop[i] - ll[i]:
            for j in range(v.shape[1]):
                v[i, j] = prop[i, j]
            ll[i] = ll_prop[i]
            n_acc += 1
    return n_acc


def same_libm() -> bool:
    """Whether numpy's exponential and logarithms are the C library's, as the compiled
    loops' are (numpy's own vector versions, on some processors, differ in the last bit:
    there the numpy path keeps the numbers)."""
    v = np.linspace(-40.0, 5.0, 1999)
    p = np.linspace(1e-3, 1.0, 1999)
    return (
        np.array_equal(np.exp(v), [math.exp(t) for t in v])
        and np.array_equal(np.log(p), [math.log(t) for t in p])
        and np.array_equal(np.log1p(p), [math.log1p(t) for t in p])
    )


def same_sums() -> bool:
    """Whether numpy's sums are in :func:`_pairwise_sum`'s order along a contiguous row (from
    its reduction's initial 0.0) and row by row across rows, as the compiled loops add."""
    pairwise = _pairwise_sum.py_func  # the same operations, without compiling at import
    rng = np.random.default_rng(0)
    x = rng.standard_normal((64, 40)) * np.exp(rng.uniform(-20.0, 20.0, (64, 40)))
    for r in (3, 7, 8, 13, 16, 40):
        a = np.ascontiguousarray(x[:, :r])
        if not np.array_equal(a.sum(axis=1), [0.0 + pairwise(row, r) for row in a]):
            return False
    by_rows = np.zeros(x.shape[1])
    for row in x:
        by_rows += row
    return bool(np.array_equal(x.sum(axis=0), by_rows))


COMPILED_ROWS = same_libm()
"""Whether :func:`strict_rows` gives numpy's numbers here (else the numpy path runs)."""
COMPILED_SAMPLER = COMPILED_ROWS and same_sums()
"""Whether :func:`relative_points`, :func:`relative_target` and :func:`accept_rows` give the
numpy path's numbers here (else the relative sampler runs its numpy path)."""


def warm_up() -> None:
    """Load (or, on the first run after an install, compile) the loops now: numba compiles on
    the first call and caches the machine code on disk, and a later process still spends a
    moment loading it. A belief worker calls this before it takes a step."""
    x = np.zeros((1, 2))
    ones = np.ones((1, 2))
    strict_rows(x, np.zeros(1, np.intp), ones, ones, ones, 0.1, True, np.empty((1, 2)))
    # The relative sampler's loops, with the argument types it passes (a 2-chain sampler
    # over 1 cost, its log rationality and margin, on one strict and one "equal" answer).
    pts = np.zeros((2, 3))
    direction, prior, out = np.empty((2, 1)), np.empty(2), np.empty(2)
    relative_points(pts, 1, np.zeros((2, 1)), 2.0, direction, prior)
    row = np.zeros(1, np.intp)
    scalars = np.array([0.1, 0.02, 4.0, 1e-12, 0.0, 0.0, 1.0, 0.0, 1.0])
    relative_target(-ones, row, row, row, row, pts, 1, 2, np.zeros(2), scalars, True, prior, out)
    accept_rows(np.ones(2), out, out.copy(), pts.copy(), pts)
