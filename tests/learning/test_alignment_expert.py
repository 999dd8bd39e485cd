"""Alignment (cosine, mean-centred for traversability) and the simulated expert."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from backend.learning import SimulatedExpert, alignment, sample_alignment, weights_vector


def test_alignment_hand_cases() -> None:
    assert alignment([1.0, 0.0, 0.0], [2.0, 0.0, 0.0], "concealment") == pytest.approx(1.0)
    assert alignment([1.0, 0.0], [0.0, 1.0], "concealment") == pytest.approx(0.0)
    # A constant shift changes no traversability preference.
    assert alignment([1.0, 0.0], [10.0, 9.0], "traversability") == pytest.approx(1.0)
    assert alignment([0.0, 1.0], [10.0, 9.0], "traversability") == pytest.approx(-1.0)
    with pytest.raises(ValueError, match="undefined"):
        alignment([1.0, 0.0], [3.0, 3.0], "traversability")
    with pytest.raises(ValueError, match="mode"):
        alignment([1.0], [1.0], "speed")


@given(
    w=arrays(np.float64, 5, elements=st.floats(-1, 1)),
    c=st.floats(-5, 5),
)
def test_traversability_alignment_ignores_shifts(w: np.ndarray, c: float) -> None:
    if np.ptp(w) < 1e-3:
        return
    assert alignment(w + c, w, "traversability") == pytest.approx(1.0, abs=1e-9)


def test_sample_alignment_is_the_mean_of_the_sample_cosines() -> None:
    samples = np.array([[1.0, 0.0], [0.0, 1.0]])
    assert sample_alignment(samples, [1.0, 0.0], "concealment") == pytest.approx(0.5)


def test_expert_answers_with_the_softmax_probabilities() -> None:
    expert = SimulatedExpert([1.0, 0.0], beta=2.0, mode="concealment", seed=3, delta=0.5)
    phi_a, phi_b = np.array([0.6, 0.0]), np.array([0.2, 0.0])
    p = expert.probabilities(phi_a, phi_b)
    answers = [expert.answer(phi_a, phi_b) for _ in range(4000)]
    freq = [answers.count(c) / len(answers) for c in ("a", "b", "equal")]
    # 4000 draws: each frequency within 4 standard errors (< 0.032).
    assert np.allclose(freq, p, atol=0.032)
    again = SimulatedExpert([1.0, 0.0], beta=2.0, mode="concealment", seed=3, delta=0.5)
    assert [again.answer(phi_a, phi_b) for _ in range(50)] == answers[:50]


def test_a_rational_expert_prefers_the_better_trajectory() -> None:
    expert = SimulatedExpert(
        {"tree": 1.0, "water": -1.0}, beta=1e4, seed=0, group_names=("tree", "water"), delta=0.0
    )
    assert expert.answer([0.9, 0.1], [0.1, 0.9]) == "a"
    assert expert.answer([0.1, 0.9], [0.9, 0.1]) == "b"


def test_weights_by_name() -> None:
    assert weights_vector({"b": 2.0}, ("a", "b")).tolist() == [0.0, 2.0]
    with pytest.raises(ValueError, match="Unknown group"):
        weights_vector({"c": 1.0}, ("a", "b"))
