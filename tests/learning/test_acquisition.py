"""Acquisition functions against direct per-pair, per-sample loops."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.learning import SoftmaxUser, disagreement, mutual_information, regret, volume_removal
from backend.learning.acquisition import (
    _BOUND_SLACK,
    _information_bound,
    _PairSums,
    easy_information,
    pair_indices,
    pair_position,
    thompson,
)


def entropy(p: np.ndarray) -> float:
    return -sum(float(x) * math.log(x) for x in p if x > 0)


def loop_scores(utilities: np.ndarray, delta: float) -> tuple[list[float], list[float]]:
    """Mutual information and volume removal one pair and one sample at a time."""
    user = SoftmaxUser(beta=1.0, delta=delta)
    m, k = utilities.shape
    mi, vr = [], []
    for i, j in zip(*pair_indices(k), strict=True):
        probs = [user.response_probabilities(utilities[s, i] - utilities[s, j]) for s in range(m)]
        pbar = np.mean(probs, axis=0)
        mi.append(entropy(pbar) - sum(entropy(p) for p in probs) / m)
        vr.append(1.0 - float((pbar**2).sum()))
    return mi, vr


@pytest.mark.parametrize("delta", [0.0, 0.5, 2.0])
def test_mutual_information_and_volume_removal_equal_the_loop(delta: float) -> None:
    rng = np.random.default_rng(1)
    u = rng.normal(0.0, 4.0, (60, 9))
    u[:, 3] += 200.0  # saturated pairs stay exact
    mi, vr = loop_scores(u, delta)
    assert np.max(np.abs(mutual_information(u, delta) - mi)) < 1e-9
    assert np.max(np.abs(volume_removal(u, delta) - vr)) < 1e-9


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), delta=st.floats(0.0, 3.0), m=st.integers(1, 12))
def test_mutual_information_is_between_zero_and_the_outcome_entropy(
    seed: int, delta: float, m: int
) -> None:
    u = np.random.default_rng(seed).normal(0.0, 5.0, (m, 6))
    mi = mutual_information(u, delta)
    n_outcomes = 3 if delta > 0 else 2
    assert np.all(mi >= -1e-12) and np.all(mi <= math.log(n_outcomes) + 1e-12)
    if m == 1:  # one sample knows the answer's distribution: nothing to learn
        assert np.allclose(mi, 0.0, atol=1e-12)


def test_two_samples_that_disagree_make_an_informative_pair() -> None:
    u = np.array([[10.0, 0.0, 0.0], [0.0, 10.0, 0.0]])
    mi = mutual_information(u, 0.0)
    # Pair (0, 1): the samples disagree sharply; pair (0, 2) and (1, 2): half agree.
    assert np.argmax(mi) == pair_position(0, 1, 3)
    assert mi[pair_position(0, 1, 3)] == pytest.approx(math.log(2), abs=1e-3)


def test_disagreement_counts_votes() -> None:
    u = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    assert disagreement(u).tolist() == [0.25]
    assert disagreement(u[:2]).tolist() == [0.0]


def test_regret_equals_the_loop() -> None:
    rng = np.random.default_rng(2)
    r = rng.normal(size=(40, 6))
    m, k = r.shape
    best = r.argmax(axis=1)
    expected = []
    for i, j in zip(*pair_indices(k), strict=True):
        loss_i = sum(r[s, i] - r[s, j] for s in range(m) if best[s] == i)
        loss_j = sum(r[s, j] - r[s, i] for s in range(m) if best[s] == j)
        n_i, n_j = (best == i).sum(), (best == j).sum()
        p_i, p_j = n_i / m, n_j / m
        e_i = loss_i / n_i if n_i else 0.0
        e_j = loss_j / n_j if n_j else 0.0
        expected.append(p_i * p_j * (e_i + e_j))
    assert np.allclose(regret(r), expected, atol=1e-12)


def test_thompson_compares_the_two_samples_favourites() -> None:
    r = np.array([[3.0, 0.0, 1.0], [0.0, 3.0, 1.0]])
    scores = thompson(r, np.random.default_rng(0))
    assert np.argmax(scores) == pair_position(0, 1, 3)


def plain_easy_information(u: np.ndarray, delta: float, deltas: np.ndarray) -> np.ndarray:
    """easy_information written out over whole (samples, pairs) arrays, with no shortcut."""
    i, j = pair_indices(u.shape[1])
    d = u[:, i] - u[:, j]
    with np.errstate(over="ignore"):
        pa = 1.0 / (1.0 + np.exp(delta - d))
        pb = 1.0 / (1.0 + np.exp(delta + d))
    p = np.stack([pa, pb, np.maximum(1.0 - pa - pb, 0.0)])
    h = -np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0).sum(axis=0)
    pbar = p.mean(axis=1)
    mi = -np.where(pbar > 0, pbar * np.log(np.where(pbar > 0, pbar, 1.0)), 0.0).sum(0) - h.mean(0)
    amb = (np.abs(d[:250]) < deltas[:250, None]).mean(axis=0)
    score = mi * (1.0 - amb)
    return np.where(amb > 0.3, score - (abs(score.max()) + 1.0), score)


@pytest.mark.parametrize("delta", [0.0, 0.3, 1.5])
@pytest.mark.parametrize("seed", range(4))
def test_information_bound_is_above_mutual_information(delta: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    u = rng.normal(0.0, rng.choice([0.5, 4.0, 30.0]), (300, 14))
    u[:, 2] += 300.0  # saturated pairs too
    bound = _information_bound(_PairSums(u, delta, entropies=False, bound=True))
    # Above to rounding (a thousand times less than the slack the pruning adds).
    assert (bound + _BOUND_SLACK / 1000 >= mutual_information(u, delta)).all()


@pytest.mark.parametrize("n", [1, 3, 40])
@pytest.mark.parametrize("seed", range(6))
def test_easy_information_of_the_best_pairs_equals_the_plain_scores(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    m, k = int(rng.choice([260, 600])), int(rng.choice([12, 60]))  # the plain path, the bound's
    u = rng.normal(0.0, 1.0, (m, 3)) @ rng.uniform(0.0, 6.0, (3, k))  # few directions, many ties
    delta = float(rng.choice([0.0, 0.4, 1.0]))
    deltas = rng.uniform(0.2, 1.0, m)
    excluded = rng.random(k * (k - 1) // 2) < 0.3
    plain = plain_easy_information(u, delta, deltas)
    assert np.allclose(easy_information(u, delta, deltas), plain, rtol=1e-9, atol=1e-12)
    fast = easy_information(u, delta, deltas, best_of=(excluded, n))
    known = np.isfinite(fast)
    assert np.allclose(fast[known], plain[known], rtol=1e-9, atol=1e-12)
    # The n best pairs not excluded, in order, and the best of all are the same.
    free = np.flatnonzero(~excluded)
    best = free[np.argsort(-plain[free], kind="stable")[:n]]
    assert known[best].all()
    assert (free[np.argsort(-fast[free], kind="stable")[:n]] == best).all()
    assert int(np.argmax(np.where(excluded, -np.inf, fast))) == best[0]
    assert fast.max() == pytest.approx(plain.max(), rel=1e-9)


def test_the_bound_leaves_most_pairs_uncomputed_when_one_pair_is_clearly_best() -> None:
    rng = np.random.default_rng(3)
    # Samples that agree on most pairs, as a belief after a few answers does.
    u = rng.normal(0.0, 20.0, 60) + rng.normal(0.0, 2.0, (500, 60))
    fast = easy_information(u, 0.5, np.full(500, 0.5), best_of=(np.zeros(1770, bool), 1))
    assert np.isfinite(fast).sum() < 1770 // 2
