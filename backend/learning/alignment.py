"""How close learned weights are to the true ones: cosine alignment.

For traversability the features are one-hot means that sum to one along every
trajectory, so ``w`` and ``w + c * 1`` rank every pair alike: both vectors are
mean-centred before the cosine, and the figure measures only what preferences
can reveal. For concealment the raw vectors are compared.

``alignment`` is the cosine of the (posterior-mean) weights, the figure the
thesis reports; ``sample_alignment`` is APReL's metric, the mean over posterior
samples of their cosine with the truth (Biyik et al., APReL, HRI 2022).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.planning.costs import check_mode


def _prepare(x: ArrayLike, mode: str, what: str) -> NDArray[np.float64]:
    check_mode(mode)
    v = np.asarray(x, dtype=np.float64)
    if v.ndim == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"The {what} weights must be a finite vector; got {x!r}.")
    if mode == "traversability":
        v = v - v.mean(axis=-1, keepdims=True)
    return v


def alignment(learned: ArrayLike, true: ArrayLike, mode: str) -> float:
    """Cosine of learned and true (G,) weights, mean-centred for traversability.

    Examples
    --------
    >>> round(alignment([1.0, 0.0], [3.0, 2.0], "traversability"), 6)
    1.0
    >>> round(alignment([1.0, 0.0], [1.0, 1.0], "concealment"), 4)
    0.7071
    """
    a = _prepare(learned, mode, "learned")
    t = _prepare(true, mode, "true")
    if a.shape != t.shape:
        raise ValueError(f"learned weights have shape {a.shape} but true ones {t.shape}.")
    nt = float(np.linalg.norm(t))
    if nt == 0:
        raise ValueError(
            "The true weights make every trajectory equally good (all equal for traversability, "
            "or all zero); alignment is undefined."
        )
    na = float(np.linalg.norm(a))
    return float(a @ t / (na * nt)) if na > 0 else 0.0


def unit_weights(weights: ArrayLike, mode: str) -> NDArray[np.float64]:
    """``weights`` as a unit vector, mean-centred first for traversability: the form of a
    simulated person's true preferences, which :func:`alignment` compares alike.

    Examples
    --------
    >>> unit_weights([3.0, 1.0], "traversability").tolist()
    [0.7071067811865475, -0.7071067811865475]

    Raises
    ------
    ValueError
        For weights that prefer nothing (all equal for traversability, or all zero).
    """
    v = _prepare(weights, mode, "true")
    norm = float(np.linalg.norm(v))
    if not norm > 0:
        raise ValueError(
            "The weights make every trajectory equally good (all equal for traversability, "
            "or all zero): they prefer nothing."
        )
    return v / norm


def sample_alignment(samples: ArrayLike, true: ArrayLike, mode: str) -> float:
    """APReL's metric: the mean over (M, G) samples of each one's alignment with ``true``."""
    s = _prepare(samples, mode, "sampled")
    t = _prepare(true, mode, "true")
    if s.ndim != 2 or s.shape[1] != t.shape[-1]:
        raise ValueError(f"samples must be (M, {t.shape[-1]}); got shape {s.shape}.")
    nt = float(np.linalg.norm(t))
    if nt == 0:
        raise ValueError(
            "The true weights make every trajectory equally good; alignment is undefined."
        )
    ns = np.linalg.norm(s, axis=1)
    cos = np.divide(s @ t, ns * nt, out=np.zeros(s.shape[0]), where=ns > 0)
    return float(cos.mean())
