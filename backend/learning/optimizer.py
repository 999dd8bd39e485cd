"""Query optimizers: which pair (or batch of pairs) of candidates to ask next.

``select_query`` searches all K(K-1)/2 pairs exhaustively (the scores of
:mod:`backend.learning.acquisition` are computed for every pair at once).
``select_batch`` picks b pairs to ask together, after Biyik & Sadigh, "Batch
Active Preference-Based Learning of Reward Functions" (CoRL 2018) and Biyik et
al., "Batch Active Learning Using Determinantal Point Processes" (2019), as
APReL's batch optimizers do:

- ``greedy``: the b best-scoring pairs;
- ``medoids``: the ``reduced_size`` best pairs, clustered into b groups by their
  feature differences (k-medoids), one medoid per group, so that the batch asks
  about different directions of the weights;
- ``dpp``: from the same reduced set, the b pairs that maximise the determinant
  of a kernel of quality (score) times similarity (greedy MAP of a
  determinantal point process), trading informativeness against redundancy.

A pair already asked is never asked again. When the acquisition cannot tell
the remaining pairs apart (every score equal, e.g. regret once every sample
agrees on the best candidate), mutual information ranks them instead.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.learning.acquisition import acquisition_scores, pair_indices, pair_position
from backend.learning.belief import SamplingBelief

BatchMethod = Literal["greedy", "medoids", "dpp"]
"""How a batch of pairs is chosen."""
BATCH_METHODS: tuple[str, ...] = get_args(BatchMethod)

_CAUTIOUS_QUANTILE = 0.9
_EASE_FACTOR = 2.0
"""Relative model: the quantile of the margin's posterior below which a pair counts as ambiguous."""


def _rng(
    belief: SamplingBelief, rng: np.random.Generator | None, seed: int | None
) -> np.random.Generator:
    if rng is not None:
        return rng
    # Deterministic by default: the same belief picks the same query.
    return np.random.default_rng([belief.seed if seed is None else int(seed), belief.n_answers, 7])


def _masked_scores(
    features: ArrayLike,
    belief: SamplingBelief,
    acquisition: str,
    asked: Iterable[Iterable[int]],
    rng: np.random.Generator,
    wanted: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """(K, G) features, (P,) scores with asked pairs at -inf, and the (P,) mask of asked pairs.

    Only the ``wanted`` best unasked pairs are used: a pair the acquisition proves
    is not among them may score -inf too (see ``best_of`` of ``acquisition_scores``).
    """
    phi = np.asarray(features, dtype=np.float64)
    if phi.ndim != 2 or phi.shape[1] != belief.n_features:
        raise ValueError(
            f"features must be a (K, {belief.n_features}) array; got shape {phi.shape}."
        )
    k = phi.shape[0]
    if k < 2:
        raise ValueError(f"A query needs at least two candidates; there are {k}.")
    mask = np.zeros(k * (k - 1) // 2, bool)
    for pair in asked:
        members = sorted(set(int(x) for x in pair))
        if len(members) == 2 and 0 <= members[0] and members[1] < k:
            mask[pair_position(members[0], members[1], k)] = True
    if mask.all():
        raise ValueError(
            f"Every one of the {mask.size} pairs of the {k} candidates has been asked; "
            "make more candidates to ask more."
        )
    deltas = belief.delta_samples
    beta = belief.beta_samples
    # The margin the scores use: the posterior's (it is fixed unless inferred).
    delta = float(np.median(deltas)) if belief.infer_delta else belief.user.delta
    if belief.relative:
        # A relative margin m: the scores see Biyik's weak comparison with the same
        # width in log-odds (beta m), a fast stand-in for the belief's own model, and
        # call a pair ambiguous below a cautious margin (the posterior's upper decile).
        delta = float(np.median(beta * deltas)) if belief.user.weak else 0.0
        cautious = _EASE_FACTOR * float(np.quantile(belief.delta_samples, _CAUTIOUS_QUANTILE))
        deltas = beta * cautious
    args = (belief.samples, beta, phi, delta, rng)
    scores = acquisition_scores(
        acquisition, *args, relative=belief.relative, deltas=deltas, best_of=(mask, wanted)
    )
    free = scores[~mask]
    if (
        acquisition not in ("mutual_information", "random", "easy_information")
        and free.max() == free.min()
    ):
        scores = acquisition_scores(
            "mutual_information", *args, relative=belief.relative, deltas=deltas
        )
    scores = np.where(mask, -np.inf, scores)
    return phi, scores, mask


def select_query(
    features: ArrayLike,
    belief: SamplingBelief,
    *,
    acquisition: str = "mutual_information",
    asked: Iterable[Iterable[int]] = (),
    rng: np.random.Generator | None = None,
    seed: int | None = None,
) -> tuple[int, int]:
    """The pair ``(i, j)``, ``i < j``, that the acquisition function scores highest.

    Parameters
    ----------
    features
        (K, G) the candidates' features.
    belief
        The current belief.
    acquisition
        One of :data:`~backend.learning.acquisition.ACQUISITIONS`.
    asked
        Pairs already asked (e.g. a set of ``frozenset({i, j})``); never returned.
    rng, seed
        Randomness for "thompson" and "random"; by default derived from the
        belief's seed and number of answers, so the choice is reproducible.

    Raises
    ------
    ValueError
        If fewer than two candidates, every pair was asked, or an unknown acquisition.
    """
    _, scores, _ = _masked_scores(
        features, belief, acquisition, asked, _rng(belief, rng, seed), wanted=1
    )
    i, j = pair_indices(int(np.asarray(features).shape[0]))
    best = int(np.argmax(scores))
    return int(i[best]), int(j[best])


def _query_distance(diffs: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, N) distance between queries; a query's direction has no sign (A/B swapped)."""
    sq = (diffs**2).sum(axis=1)
    dot = diffs @ diffs.T
    same = np.sqrt(np.maximum(sq[:, None] + sq[None, :] - 2 * dot, 0.0))
    flipped = np.sqrt(np.maximum(sq[:, None] + sq[None, :] + 2 * dot, 0.0))
    return np.minimum(same, flipped)


def _k_medoids(dist: NDArray[np.float64], b: int, first: int) -> list[int]:
    """Indices of ``b`` medoids of the (N, N) distances (Voronoi iteration, farthest-first start)."""
    medoids = [first]
    while len(medoids) < b:
        gap = dist[:, medoids].min(axis=1)
        gap[medoids] = -1.0  # never the same pair twice, even among identical queries
        medoids.append(int(np.argmax(gap)))
    for _ in range(50):
        assign = np.argmin(dist[:, medoids], axis=1)
        new = []
        for c in range(b):
            members = np.nonzero(assign == c)[0]
            if members.size == 0:
                new.append(medoids[c])
                continue
            within = dist[np.ix_(members, members)].sum(axis=1)
            new.append(int(members[np.argmin(within)]))
        if len(set(new)) < b or new == medoids:
            break
        medoids = new
    return medoids


def _dpp_greedy(quality: NDArray[np.float64], sim: NDArray[np.float64], b: int) -> list[int]:
    """Greedy MAP of the DPP with kernel ``L = diag(q) S diag(q)``: ``b`` indices."""
    kernel = quality[:, None] * sim * quality[None, :]
    chosen: list[int] = []
    n = kernel.shape[0]
    for _ in range(b):
        best, best_val = -1, -np.inf
        for c in range(n):
            if c in chosen:
                continue
            idx = [*chosen, c]
            sign, logdet = np.linalg.slogdet(kernel[np.ix_(idx, idx)] + 1e-12 * np.eye(len(idx)))
            val = logdet if sign > 0 else -np.inf
            if val > best_val:
                best, best_val = c, val
        if best < 0:  # degenerate kernel: fill up with the best remaining quality
            best = next(c for c in np.argsort(-quality) if c not in chosen)
        chosen.append(int(best))
    return chosen


def select_batch(
    features: ArrayLike,
    belief: SamplingBelief,
    b: int,
    *,
    acquisition: str = "mutual_information",
    method: str = "greedy",
    asked: Iterable[Iterable[int]] = (),
    rng: np.random.Generator | None = None,
    seed: int | None = None,
    reduced_size: int = 100,
) -> list[tuple[int, int]]:
    """``b`` distinct, never-asked pairs to ask together, best first.

    Parameters
    ----------
    b
        Batch size, at least 1.
    method
        "greedy", "medoids" or "dpp" (see the module docstring).
    reduced_size
        How many of the best pairs "medoids" and "dpp" choose among (at least ``b``).

    Other parameters are those of :func:`select_query`.

    Raises
    ------
    ValueError
        If fewer than ``b`` pairs remain unasked, or an unknown method.
    """
    if method not in BATCH_METHODS:
        raise ValueError(
            f"Unknown batch method {method!r}; choose one of {', '.join(BATCH_METHODS)}."
        )
    b = int(b)
    if b < 1:
        raise ValueError(f"The batch size must be at least 1; got {b}.")
    # The pairs the batch is chosen among: the b best, or the reduced_size best.
    wanted = b if method == "greedy" else max(b, int(reduced_size))
    phi, scores, mask = _masked_scores(
        features, belief, acquisition, asked, _rng(belief, rng, seed), wanted=wanted
    )
    free = int((~mask).sum())
    if free < b:
        raise ValueError(f"Only {free} pairs are left unasked, fewer than the batch of {b}.")
    i, j = pair_indices(phi.shape[0])
    # Stable sort: ties keep pair order, so the choice is reproducible.
    order = np.argsort(-scores, kind="stable")[:free]
    if method == "greedy":
        top = order[:b]
    else:
        pool = order[: max(b, min(int(reduced_size), free))]
        diffs = phi[i[pool]] - phi[j[pool]]
        dist = _query_distance(diffs)
        if method == "medoids":
            picked = _k_medoids(dist, b, 0)
        else:
            q = scores[pool]
            span = float(q.max() - q.min())
            quality = (q - q.min()) / span + 0.05 if span > 0 else np.ones(q.size)
            scale = float(np.median(dist[dist > 0])) if (dist > 0).any() else 1.0
            sim = np.exp(-((dist / scale) ** 2))
            picked = _dpp_greedy(quality, sim, b)
        top = pool[sorted(picked, key=lambda p: -scores[pool[p]])]
    return [(int(i[p]), int(j[p])) for p in top]
