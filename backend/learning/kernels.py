"""Compiled loops of the relative model's likelihood, to the last bit numpy's numbers.

The samplers (:class:`~backend.learning.belief.SamplingBelief`'s and the pooled
model's, :mod:`backend.learning.pooled`) spend most of their time on each strict
answer's log-probability at every chain: :func:`strict_rows` does
:meth:`SamplingBelief.strict_log_p`'s operations in its order, in one pass per
answer. Its exponentials and logarithm are the C library's, as numpy's are on most
processors; where numpy has vector versions of its own (which may differ in the
last bit) :data:`COMPILED_ROWS` is False and the callers keep the numpy path.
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


COMPILED_ROWS = same_libm()
"""Whether :func:`strict_rows` gives numpy's numbers here (else the numpy path runs)."""


def warm_up() -> None:
    """Load (or, on the first run after an install, compile) the loops now: numba compiles on
    the first call and caches the machine code on disk, and a later process still spends a
    moment loading it. A belief worker calls this before it takes a step."""
    x = np.zeros((1, 2))
    ones = np.ones((1, 2))
    strict_rows(x, np.zeros(1, np.intp), ones, ones, ones, 0.1, True, np.empty((1, 2)))
