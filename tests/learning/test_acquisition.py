"""Acquisition functions against direct per-pair, per-sample loops."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.learning import SoftmaxUser, disagreement, mutual_information, regret, volume_removal
from backend.learning.acquisition import pair_indices, pair_position, thompson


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
