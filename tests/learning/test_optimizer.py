"""Query optimizers: never the same pair twice, batches, and active beats random."""

from __future__ import annotations

import numpy as np
import pytest

from backend.learning import (
    ACQUISITIONS,
    BATCH_METHODS,
    SamplingBelief,
    SimulatedExpert,
    alignment,
    select_batch,
    select_query,
    volume_removal,
)
from backend.learning.acquisition import pair_indices
from backend.learning.query import Answer
from backend.learning.simulate import simulate_session


def small_problem(seed: int, k: int = 20, g: int = 5) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    phi = rng.random((k, g))
    true = rng.standard_normal(g)
    return phi, true / np.linalg.norm(true)


@pytest.mark.parametrize("acquisition", ACQUISITIONS)
def test_never_the_same_pair_twice(acquisition: str) -> None:
    phi, true = small_problem(0, k=6)
    expert = SimulatedExpert(true, beta=30, mode="concealment", seed=0)
    belief = SamplingBelief(5, seed=0, n_samples=100).update(phi, [])
    asked: set[frozenset[int]] = set()
    answers: list[Answer] = []
    for _ in range(15):  # all 15 pairs of 6 candidates
        i, j = select_query(phi, belief, acquisition=acquisition, asked=asked)
        assert i < j and frozenset((i, j)) not in asked
        asked.add(frozenset((i, j)))
        answers.append(Answer(i, j, expert.answer(phi[i], phi[j])))
        belief = belief.update(phi, answers)
    with pytest.raises(ValueError, match="has been asked"):
        select_query(phi, belief, acquisition=acquisition, asked=asked)


def test_selection_is_reproducible() -> None:
    phi, _ = small_problem(1)
    belief = SamplingBelief(5, seed=3, n_samples=100).update(phi, [(0, 1, "a")])
    for acquisition in ("random", "thompson", "mutual_information"):
        assert select_query(phi, belief, acquisition=acquisition) == select_query(
            phi, belief, acquisition=acquisition
        )


def test_unknown_acquisition_is_refused() -> None:
    phi, _ = small_problem(1)
    with pytest.raises(ValueError, match="Unknown acquisition"):
        select_query(phi, SamplingBelief(5, n_samples=10), acquisition="best")


@pytest.mark.parametrize("method", BATCH_METHODS)
def test_batches_are_distinct_and_unasked(method: str) -> None:
    phi, _ = small_problem(2, k=12)
    belief = SamplingBelief(5, seed=0, n_samples=200).update(phi, [(0, 1, "a"), (2, 3, "b")])
    asked = {frozenset((0, 1)), frozenset((2, 3))}
    batch = select_batch(phi, belief, 6, method=method, asked=asked)
    assert len(batch) == 6
    assert len({frozenset(p) for p in batch}) == 6
    assert not {frozenset(p) for p in batch} & asked
    with pytest.raises(ValueError, match="fewer than the batch"):
        select_batch(phi, belief, 65, method=method, asked=asked)  # 66 pairs, 2 asked


def test_greedy_batch_is_the_top_scores_and_starts_with_the_best_query() -> None:
    phi, _ = small_problem(3, k=10)
    belief = SamplingBelief(5, seed=0, n_samples=200).update(phi, [(0, 1, "a")])
    batch = select_batch(phi, belief, 3, acquisition="volume_removal")
    assert batch[0] == select_query(phi, belief, acquisition="volume_removal", asked=set())
    scores = volume_removal(belief.utilities(phi), belief.user.delta)
    i, j = pair_indices(10)
    ranked = [(int(i[p]), int(j[p])) for p in np.argsort(-scores, kind="stable")[:3]]
    assert batch == ranked


def test_diverse_batches_spread_over_query_directions() -> None:
    phi, _ = small_problem(4, k=15)
    belief = SamplingBelief(5, seed=0, n_samples=200).update(phi, [])

    def spread(batch: list[tuple[int, int]]) -> float:
        d = np.array([phi[a] - phi[b] for a, b in batch])
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return float(np.abs(d @ d.T)[np.triu_indices(len(batch), 1)].mean())

    greedy = spread(select_batch(phi, belief, 5, method="greedy"))
    assert spread(select_batch(phi, belief, 5, method="medoids")) <= greedy + 1e-9
    assert spread(select_batch(phi, belief, 5, method="dpp")) <= greedy + 1e-9


def run(acquisition: str, seed: int, queries: int = 12) -> float:
    phi, true = small_problem(seed)
    expert = SimulatedExpert(true, beta=30, mode="concealment", seed=seed)
    belief = SamplingBelief(5, seed=seed, n_samples=100)
    rec = simulate_session(
        phi, expert, queries=queries, acquisition=acquisition, belief=belief, seed=seed
    )
    return rec.alignment[-1]


def run_apprel_sign(seed: int, queries: int = 12) -> float:
    """Volume removal with APReL's sign: the pair keeping the most volume."""
    phi, true = small_problem(seed)
    expert = SimulatedExpert(true, beta=30, mode="concealment", seed=seed)
    belief = SamplingBelief(5, seed=seed, n_samples=100).update(phi, [])
    asked: set[int] = set()
    i, j = pair_indices(len(phi))
    answers: list[Answer] = []
    for _ in range(queries):
        kept = -volume_removal(belief.utilities(phi), belief.user.delta)  # sum pbar^2
        kept[list(asked)] = -np.inf
        p = int(np.argmax(kept))
        asked.add(p)
        answers.append(Answer(int(i[p]), int(j[p]), expert.answer(phi[i[p]], phi[j[p]])))
        belief = belief.update(phi, answers)
    return alignment(belief.mean, true, "concealment")


def test_volume_removal_beats_random_and_apprels_sign() -> None:
    seeds = range(6)
    vr = np.mean([run("volume_removal", s) for s in seeds])
    rnd = np.mean([run("random", s) for s in seeds])
    wrong = np.mean([run_apprel_sign(s) for s in seeds])
    assert vr > rnd + 0.03
    assert wrong < rnd


def test_mutual_information_beats_random() -> None:
    seeds = range(6)
    assert (
        np.mean([run("mutual_information", s) for s in seeds])
        > np.mean([run("random", s) for s in seeds]) + 0.03
    )


def test_an_acquisition_that_cannot_rank_falls_back_to_mutual_information() -> None:
    # Every sample has the same best candidate (0), so every pair's regret is 0.
    phi = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5], [0.4, 0.6]])
    belief = SamplingBelief(2, seed=0, n_samples=100).update(phi, [(0, 1, "a")] * 10)
    assert np.all(belief.samples @ (phi[0] - phi[1]) > 0)
    asked = {frozenset((0, 1))}
    assert select_query(phi, belief, acquisition="regret", asked=asked) == select_query(
        phi, belief, acquisition="mutual_information", asked=asked
    )
