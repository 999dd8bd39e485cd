"""Acquisition functions: how much asking each pair of candidates would teach.

Each function scores every unordered pair ``(i, j), i < j`` of K candidates,
in ``numpy.triu_indices(K, 1)`` order, from the belief's M posterior samples,
all pairs at once (APReL scores one query at a time in a Python loop, with one
Python call per sample). Inputs are ``utilities`` ``U[m, k] = beta_m * w_m . phi_k``
or, for regret and Thompson sampling, rewards ``R[m, k] = w_m . phi_k``.

- ``mutual_information`` (the default), Biyik et al., "Asking Easy Questions"
  (CoRL 2019): ``I = H(mean_m p_m) - mean_m H(p_m)`` with ``p_m`` the outcome
  probabilities of the query under sample m (two outcomes, or three for weak
  comparisons), in nats.
- ``volume_removal``, Sadigh et al., "Active Preference-Based Learning of Reward
  Functions" (RSS 2017): the expected fraction of the belief's mass an answer
  removes, ``1 - sum_r pbar_r^2``, maximised. (APReL's code maximises
  ``sum_r pbar_r^2``, the mass *kept*, and so picks the least informative pair.)
- ``disagreement``: how evenly the samples split on which trajectory is better,
  ``v (1 - v)`` with ``v`` the fraction preferring ``i`` (query by committee; APReL's
  version picks two weight samples and plans for each, which a fixed candidate
  set cannot do).
- ``regret``, after Wilde et al., "Active Preference Learning using Maximum
  Regret" (IROS 2020): each sample's best candidate; the pair (i, j) scores
  ``p_i p_j (E[R(i) - R(j) | best is i] + E[R(j) - R(i) | best is j])``: the
  probability that i and j are the two answers in contention times the reward
  lost by taking the wrong one.
- ``thompson``: draw two samples, score a pair by how good it is under them
  (``i`` best under the first and ``j`` under the second), so that the two
  trajectories each sample would pick are compared.
- ``random``: uniform scores.
- ``easy_information``: mutual information times the share of samples for
  which the pair is *not* "about equal" (``|u| >= delta``), after Biyik et al.,
  "Asking Easy Questions" (CoRL 2019) and the query ambiguity that users of
  terrain-cost learning named as their main pain (Sinclair et al., RO-MAN 2025):
  a pair that most samples predict about equal is never asked while a clearer
  one remains (it scores below every pair that most samples find clear).

For the relative model (:class:`~backend.learning.belief.SamplingBelief` with
``relative=True``) a candidate's reward is minus the log of its cost, so the
same formulas apply to ``u = beta * log(C_j / C_i)``. A lapse in the user model
lowers every pair's information by about the same factor; the scores leave it out.

The pair loop runs over blocks of the pair triangle (part of a row ``i``,
about 131,072 (pair, sample) values) with five preallocated buffers, so memory
stays at a few K x M arrays whatever the number of pairs, the buffers stay in
cache, and no block allocates. When only the best few pairs are wanted,
``easy_information`` first bounds every pair without a logarithm and computes
exactly only the pairs the bound cannot rule out (``best_of``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

Acquisition = Literal[
    "mutual_information",
    "volume_removal",
    "disagreement",
    "regret",
    "thompson",
    "random",
    "easy_information",
]
"""The name of an acquisition function."""
ACQUISITIONS: tuple[str, ...] = get_args(Acquisition)

_BLOCK_ELEMENTS = 1 << 17
"""(pair, sample) values per block of the pair loop: five float64 buffers of 1 MiB."""

_MAX_SPREAD = 300.0
"""|scaled reward - its mean over candidates| is clipped here so exp() cannot overflow;
beyond ~40 every probability is already 0 or 1 to double precision."""


def pair_indices(k: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(P,) first and (P,) second index of every pair ``i < j`` of ``k`` candidates."""
    return np.triu_indices(k, 1)


def pair_position(i: int, j: int, k: int) -> int:
    """Position of the pair {i, j} in :func:`pair_indices` order."""
    a, b = (i, j) if i < j else (j, i)
    return a * k - a * (a + 1) // 2 + (b - a - 1)


def _entropy(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Entropy in nats along the last axis, with 0 log 0 = 0."""
    safe = np.where(p > 0, p, 1.0)
    return -(p * np.log(safe)).sum(axis=-1)


class _PairSums:
    """Per-pair sums over samples of the quantities the outcome probabilities give.

    For each pair (i, j) and sample m, with ``u = U_i - U_j``, ``t = e^u``,
    ``a = e^delta``: ``P(a) = t / (t + a)``, ``P(b) = 1 / (1 + a t)`` and, for weak
    comparisons, ``P(equal) = (a^2 - 1) P(a) P(b)``. ``exp`` is taken once per
    (sample, candidate), not per (sample, pair): ``t = e^{U_i} e^{-U_j}``.

    ``pairs`` (positions in :func:`pair_indices` order) restricts the sums to those pairs.
    ``bound`` computes only what :func:`_information_bound` needs, in fewer passes
    (``P(a) P(b) = P(a) / (a t + 1)`` and the sum of ``P(b)`` from the others), so
    the sums may differ from the exact ones in the last bits.
    """

    _ut: NDArray[np.float64]
    """(K, M) the centred utilities, one row per candidate."""
    _e: NDArray[np.float64]
    _einv: NDArray[np.float64]

    def __init__(
        self,
        utilities: NDArray[np.float64],
        delta: float,
        entropies: bool,
        *,
        pairs: NDArray[np.intp] | None = None,
        bound: bool = False,
        like: _PairSums | None = None,
    ) -> None:
        u = np.asarray(utilities, dtype=np.float64)
        m, k = u.shape
        self.m, self.k, self.delta = m, k, float(delta)
        self._bound = bound and not entropies
        if like is not None:  # the same utilities: reuse their per-candidate exponentials
            self._ut, self._e, self._einv = like._ut, like._e, like._einv
        else:
            # Utilities enter only through differences, so a per-sample shift changes
            # nothing and keeps exp() in range.
            centred = u - u.mean(axis=1, keepdims=True)
            np.clip(centred, -_MAX_SPREAD, _MAX_SPREAD, out=centred)
            self._ut = np.ascontiguousarray(centred.T)
            self._e = np.exp(self._ut)
            self._einv = 1.0 / self._e
        n_pairs = k * (k - 1) // 2 if pairs is None else len(pairs)
        names = ["a", "b", "ab"] + (["h"] if entropies else [])
        self.sums = {name: np.empty(n_pairs) for name in names}
        if k < 2 or n_pairs == 0:
            return
        self._a = math.exp(self.delta)
        self._c_equal = (
            math.log(math.expm1(2 * self.delta)) * math.expm1(2 * self.delta)
            if self.delta > 0
            else 0.0
        )
        # Blocks of about _BLOCK_ELEMENTS (pair, sample) values keep the work buffers
        # in cache; over all pairs, a block is part of one row i of the pair triangle.
        rows = max(1, _BLOCK_ELEMENTS // m)
        self._buf = [
            np.empty((min(rows, n_pairs), m)) for _ in range(7 if pairs is not None else 5)
        ]
        if pairs is None:
            pos = 0
            for i in range(k - 1):
                for j0 in range(i + 1, k, rows):
                    j1 = min(k, j0 + rows)
                    self._block(slice(pos, pos + j1 - j0), i, slice(j0, j1))
                    pos += j1 - j0
        else:
            first, second = pair_indices(k)
            for p0 in range(0, n_pairs, rows):
                sl = slice(p0, min(n_pairs, p0 + rows))
                self._block(sl, first[pairs[sl]], second[pairs[sl]])
        if self._bound:
            # P(b) = 1 - P(a) - P(equal), P(equal) = (a^2 - 1) P(a) P(b).
            self.sums["b"][:] = m - self.sums["a"] - math.expm1(2 * self.delta) * self.sums["ab"]

    def _block(self, sl: slice, i: int | NDArray[np.intp], j: slice | NDArray[np.intp]) -> None:
        """The sums of the pairs ``sl``: first members ``i`` (one or one per pair), second ``j``."""
        n = sl.stop - sl.start
        t, s1, s2, pa, pb = (b[:n] for b in self._buf[:5])
        if isinstance(i, np.ndarray):
            # Pairs picked from all over the triangle: gather their candidates' rows.
            ei, uti = np.take(self._e, i, axis=0, out=self._buf[5][:n]), self._buf[6][:n]
            np.take(self._ut, i, axis=0, out=uti)
        else:
            ei, uti = self._e[i], self._ut[i]
        np.multiply(self._einv[j], ei, out=t)
        a = self._a
        weak = self.delta > 0
        sums = self.sums
        if self._bound:
            np.add(t, a if weak else 1.0, out=s1)
            np.divide(t, s1, out=pa)
            sums["a"][sl] = pa.sum(axis=1)
            if weak:
                np.add(t, 1.0 / a, out=s2)
                np.divide(pa, s2, out=pb)  # a P(a) P(b)
                sums["ab"][sl] = pb.sum(axis=1) / a
            else:
                sums["ab"][sl] = sums["a"][sl] - np.einsum("ij,ij->i", pa, pa)
            return
        if weak:
            np.add(t, a, out=s1)
            np.divide(t, s1, out=pa)
            np.multiply(t, a, out=s2)
            s2 += 1.0
            np.divide(1.0, s2, out=pb)
        else:
            np.add(t, 1.0, out=s1)
            np.divide(t, s1, out=pa)
            np.subtract(1.0, pa, out=pb)
        sums["a"][sl] = pa.sum(axis=1)
        sums["b"][sl] = pb.sum(axis=1)
        sums["ab"][sl] = np.einsum("ij,ij->i", pa, pb)
        if "h" in sums:
            du = t if weak else s2  # a free buffer for u = U_i - U_j
            np.subtract(uti, self._ut[j], out=du)
            np.log(s1, out=s1)
            if weak:
                # log P(a) = u - log(t + a); log P(b) = -log(1 + a t);
                # -H = lA (1 - pB) + lB (1 - pA) + log(a^2 - 1) P(equal).
                np.subtract(du, s1, out=s1)  # s1 = log P(a)
                np.log(s2, out=s2)  # s2 = -log P(b)
                neg_h = (
                    s1.sum(axis=1)
                    - np.einsum("ij,ij->i", s1, pb)
                    - s2.sum(axis=1)
                    + np.einsum("ij,ij->i", s2, pa)
                    + self._c_equal * sums["ab"][sl]
                )
                sums["h"][sl] = -neg_h
            else:
                # H = log(1 + t) - P(a) u for the two-outcome (Bradley-Terry) query.
                sums["h"][sl] = s1.sum(axis=1) - np.einsum("ij,ij->i", pa, du)

    def mean_probabilities(self) -> NDArray[np.float64]:
        """(P, n_outcomes) the outcome probabilities averaged over samples."""
        pa = self.sums["a"] / self.m
        pb = self.sums["b"] / self.m
        if self.delta > 0:
            pe = math.expm1(2 * self.delta) * self.sums["ab"] / self.m
            return np.stack([pa, pb, pe], axis=1)
        return np.stack([pa, pb], axis=1)


def mutual_information(utilities: NDArray[np.float64], delta: float) -> NDArray[np.float64]:
    """(P,) mutual information in nats between each pair's answer and the weights.

    Parameters
    ----------
    utilities
        (M, K) ``beta_m * w_m . phi_k``.
    delta
        The weak-comparison margin; 0 for two-outcome preference queries.

    Examples
    --------
    >>> u = np.array([[0.0, 5.0], [5.0, 0.0]])  # two samples that disagree
    >>> bool(mutual_information(u, 0.0)[0] > 0.6)
    True
    """
    return _information(_PairSums(utilities, delta, entropies=True))


def _information(sums: _PairSums) -> NDArray[np.float64]:
    """(P,) mutual information of the pairs of ``sums`` (computed with entropies)."""
    return _entropy(sums.mean_probabilities()) - sums.sums["h"] / sums.m


_BOUND_SLACK = 1e-9
"""Nats added to :func:`_information_bound` so that rounding cannot put a pair's
computed information above its bound (both are sums of a thousand terms near 1)."""


def _information_bound(sums: _PairSums) -> NDArray[np.float64]:
    """(P,) an upper bound on each pair's mutual information, without a logarithm per sample.

    ``I = H(pbar) - mean_m H(p_m)``, and each sample's entropy is at least
    ``4 a ln 2 P(a) P(b)`` (``a = e^delta``): it is at least the binary entropy of
    ``P(a)`` and of ``P(b)`` (grouping the other outcomes), so at least their mean,
    at least ``2 ln 2 (P(a) (1 - P(a)) + P(b) (1 - P(b)))`` (binary entropy
    ``>= 4 ln 2 p (1 - p)``), which is ``2 ln 2 (2 P(a) P(b) + P(equal) (P(a) + P(b)))``,
    and ``P(a) + P(b) = 1 - P(equal) >= 2 / (a + 1)`` as ``P(equal) <= (a - 1) / (a + 1)``.
    """
    a = math.exp(sums.delta)
    floor = 4 * a * math.log(2) * sums.sums["ab"] / sums.m
    return _entropy(sums.mean_probabilities()) - floor


def volume_removal(utilities: NDArray[np.float64], delta: float) -> NDArray[np.float64]:
    """(P,) expected fraction of belief volume an answer removes, ``1 - sum_r pbar_r^2``."""
    pbar = _PairSums(utilities, delta, entropies=False).mean_probabilities()
    return 1.0 - (pbar**2).sum(axis=1)


def disagreement(utilities: NDArray[np.float64]) -> NDArray[np.float64]:
    """(P,) ``v (1 - v)``, ``v`` = the fraction of samples that rank ``i`` above ``j``."""
    u = np.asarray(utilities, dtype=np.float64)
    i, j = pair_indices(u.shape[1])
    ut = np.ascontiguousarray(u.T)
    v = np.empty(i.size)
    pos = 0
    for a in range(u.shape[1] - 1):
        n = u.shape[1] - 1 - a
        v[pos : pos + n] = (ut[a] > ut[a + 1 :]).mean(axis=1)
        pos += n
    return v * (1.0 - v)


def regret(rewards: NDArray[np.float64]) -> NDArray[np.float64]:
    """(P,) expected regret of confusing the best candidates of two samples (see module doc)."""
    r = np.asarray(rewards, dtype=np.float64)
    m, k = r.shape
    best = np.argmax(r, axis=1)
    onehot = np.zeros((m, k))
    onehot[np.arange(m), best] = 1.0
    count = onehot.sum(axis=0)
    total = onehot.T @ r  # total[i, j] = sum of R_m(j) over the samples whose best is i
    own = np.diag(total)
    i, j = pair_indices(k)
    return (count[j] * (own[i] - total[i, j]) + count[i] * (own[j] - total[j, i])) / m**2


def thompson(rewards: NDArray[np.float64], rng: np.random.Generator) -> NDArray[np.float64]:
    """(P,) a pair's reward under two random samples, each trajectory under its own."""
    r = np.asarray(rewards, dtype=np.float64)
    m, k = r.shape
    m1, m2 = rng.choice(m, 2, replace=False) if m > 1 else (0, 0)
    i, j = pair_indices(k)
    return np.maximum(r[m1, i] + r[m2, j], r[m1, j] + r[m2, i])


def random_scores(k: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """(P,) uniform random scores: a random pair."""
    return rng.random(k * (k - 1) // 2)


_AMBIGUITY_SAMPLES = 250
EASY_POWER = 1.0
"""easy_information: the score is MI times (share of samples finding the pair clear) to this power."""
EASY_MAX_AMBIGUITY = 0.3
"""easy_information: a pair that more than this share of the samples find about equal is
asked only once no clearer pair remains."""


def ambiguity(utilities: NDArray[np.float64], deltas: NDArray[np.float64]) -> NDArray[np.float64]:
    """(P,) share of samples predicting each pair "about equal": ``|U_i - U_j| < delta_m``.

    Parameters
    ----------
    utilities
        (M, K) scaled rewards.
    deltas
        (M,) each sample's margin.

    Examples
    --------
    >>> ambiguity(np.array([[0.0, 0.1, 2.0], [0.0, 1.0, 2.0]]), np.array([0.5, 0.5])).tolist()
    [0.5, 0.0, 0.0]
    """
    u = np.asarray(utilities, dtype=np.float64)
    m, k = u.shape
    d = np.asarray(deltas, dtype=np.float64).reshape(m)
    ut = np.ascontiguousarray(u.T)
    out = np.empty(k * (k - 1) // 2)
    gap, close = np.empty((max(k - 1, 0), m)), np.empty((max(k - 1, 0), m), bool)
    pos = 0
    for a in range(k - 1):
        n = k - 1 - a
        np.subtract(ut[a], ut[a + 1 :], out=gap[:n])
        np.abs(gap[:n], out=gap[:n])
        np.less(gap[:n], d, out=close[:n])
        out[pos : pos + n] = np.count_nonzero(close[:n], axis=1) / m
        pos += n
    return out


_FULL_PAIRS = 800
"""easy_information: up to this many pairs, every score is computed without the bound's pass
(which costs about as much as computing them when few pairs are left to rule out)."""


def easy_information(
    utilities: NDArray[np.float64],
    delta: float,
    deltas: NDArray[np.float64],
    *,
    best_of: tuple[NDArray[np.bool_], int] | None = None,
) -> NDArray[np.float64]:
    """(P,) mutual information times the share of samples that find the pair clear.

    Pairs that most samples find about equal (ambiguity above one half) score
    below every other pair, however informative: they are asked last.

    ``best_of = (excluded, n)`` asks only for what choosing the ``n`` best pairs
    not ``excluded`` needs: those pairs' scores are exact, and so is every score
    an upper bound (:func:`_information_bound`) cannot rule out, but a pair the
    bound proves is neither among them nor the best of all is left at -inf. The
    bound takes no logarithm per (sample, pair), which is most of the cost, and
    usually leaves a few dozen pairs of thousands to compute.
    """
    u = np.asarray(utilities, dtype=np.float64)
    # A share of samples: the first few hundred tell it to a few percent, four times faster.
    amb = ambiguity(u[:_AMBIGUITY_SAMPLES], np.asarray(deltas)[:_AMBIGUITY_SAMPLES])
    clear = (1.0 - amb) ** EASY_POWER
    easy = amb <= EASY_MAX_AMBIGUITY
    wanted = easy if best_of is None else easy & ~np.asarray(best_of[0], bool)
    n = 0 if best_of is None else int(best_of[1])
    if best_of is None or int(wanted.sum()) < n or amb.size <= _FULL_PAIRS:
        # Every score, or too few clear pairs left: the n best include ambiguous ones, or
        # too few pairs for the bound's pass to pay for itself (a session's 15 candidates).
        score = mutual_information(u, delta) * clear
    else:
        base = _PairSums(u, delta, entropies=False, bound=True)
        bound = (_information_bound(base) + _BOUND_SLACK) * clear
        score = np.full(amb.size, -np.inf)
        done = np.zeros(amb.size, bool)
        best, nth = -np.inf, -np.inf
        while True:
            # A pair whose bound is below the best score so far cannot be the best of all,
            # nor, if clear and not excluded, one of the n best below the n-th so far.
            chunk = np.flatnonzero(~done & ((bound >= best) | (wanted & (bound >= nth))))
            if chunk.size == 0:
                break
            size = 4 * n + 256  # the highest bounds first: they settle best and nth soonest
            if chunk.size > size:
                chunk = np.sort(chunk[np.argpartition(-bound[chunk], size - 1)[:size]])
            exact = _PairSums(u, delta, True, pairs=chunk, like=base)
            score[chunk] = _information(exact) * clear[chunk]
            done[chunk] = True
            best = float(score[done].max())
            found = score[done & wanted]
            nth = (
                float(np.partition(found, found.size - n)[found.size - n])
                if found.size >= n
                else -np.inf
            )
    top = float(score.max()) if score.size else 0.0
    return np.where(easy, score, score - (abs(top) + 1.0))


def acquisition_scores(
    acquisition: str,
    samples: NDArray[np.float64],
    beta: NDArray[np.float64],
    features: NDArray[np.float64],
    delta: float,
    rng: np.random.Generator,
    *,
    relative: bool = False,
    deltas: NDArray[np.float64] | None = None,
    best_of: tuple[NDArray[np.bool_], int] | None = None,
) -> NDArray[np.float64]:
    """(P,) scores of every pair under ``acquisition``, higher = ask first.

    Parameters
    ----------
    samples
        (M, G) posterior weight samples.
    beta
        (M,) rationality per sample.
    features
        (K, G) the candidates' features.
    relative
        Rewards are minus log path costs (the relative model).
    deltas
        (M,) each sample's "about equal" margin (default ``delta`` for all).
    best_of
        ``(excluded, n)``: only the ``n`` best pairs not excluded are wanted; an
        acquisition that can prove other pairs are not among them may leave
        those at -inf (see :func:`easy_information`).
    """
    rewards = np.asarray(samples) @ np.asarray(features, dtype=np.float64).T
    if relative:
        rewards = -np.log(np.maximum(-rewards, 1e-12))
    margins = np.full(rewards.shape[0], delta) if deltas is None else np.asarray(deltas)
    table: dict[str, Callable[[], NDArray[np.float64]]] = {
        "mutual_information": lambda: mutual_information(rewards * beta[:, None], delta),
        "volume_removal": lambda: volume_removal(rewards * beta[:, None], delta),
        "disagreement": lambda: disagreement(rewards),
        "regret": lambda: regret(rewards),
        "thompson": lambda: thompson(rewards, rng),
        "random": lambda: random_scores(rewards.shape[1], rng),
        "easy_information": lambda: easy_information(
            rewards * beta[:, None], delta, margins * np.ones(rewards.shape[0]), best_of=best_of
        ),
    }
    if acquisition not in table:
        raise ValueError(
            f"Unknown acquisition function {acquisition!r}; choose one of {', '.join(ACQUISITIONS)}."
        )
    return table[acquisition]()
