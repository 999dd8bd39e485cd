"""The softmax user: exact probabilities, weak comparisons, equal and skip."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.learning import Answer, PreferenceQuery, SoftmaxUser, WeakComparisonQuery
from backend.learning.query import as_answers


def test_preference_is_bradley_terry() -> None:
    user = SoftmaxUser(beta=2.0, delta=0.0)
    assert user.outcomes == ("a", "b")
    # u = beta * (R_A - R_B) = log 3  ->  P(a) = 3/4.
    p = user.response_probabilities(math.log(3.0))
    assert p == pytest.approx([0.75, 0.25], abs=1e-15)


def test_weak_comparison_matches_the_three_outcome_formula() -> None:
    user = SoftmaxUser(beta=1.0, delta=0.5)
    u = 0.8
    pa = 1 / (1 + math.exp(0.5 - u))
    pb = 1 / (1 + math.exp(0.5 + u))
    pe = (math.exp(1.0) - 1) * pa * pb
    assert user.response_probabilities(u) == pytest.approx([pa, pb, pe], abs=1e-15)
    # For an equal pair, "equal" has probability (e^{2 delta} - 1) / (1 + e^delta)^2.
    assert user.response_probabilities(0.0)[2] == pytest.approx(
        (math.e - 1) / (1 + math.exp(0.5)) ** 2
    )


@given(
    u=st.floats(-800, 800, allow_nan=False),
    delta=st.floats(0.0, 5.0, allow_nan=False),
)
def test_probabilities_sum_to_one_and_are_symmetric(u: float, delta: float) -> None:
    user = SoftmaxUser(beta=1.0, delta=delta)
    p = user.response_probabilities(u)
    assert np.all(p >= 0)
    assert p.sum() == pytest.approx(1.0, abs=1e-12)
    q = user.response_probabilities(-u)
    assert p[0] == pytest.approx(q[1], abs=1e-12)


def test_equal_needs_a_margin_and_skip_carries_nothing() -> None:
    strict = SoftmaxUser(beta=1.0, delta=0.0)
    with pytest.raises(ValueError, match="delta > 0"):
        strict.loglikelihood(0.3, "equal")
    weak = SoftmaxUser(beta=1.0, delta=1.0)
    assert weak.loglikelihood(np.array([-3.0, 0.0, 3.0]), "skip").tolist() == [0.0, 0.0, 0.0]
    # "equal" is most likely when the trajectories are equally good.
    ll = weak.loglikelihood(np.array([-2.0, 0.0, 2.0]), "equal")
    assert ll[1] > ll[0] and ll[0] == pytest.approx(ll[2])


def test_invalid_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="beta"):
        SoftmaxUser(beta=0.0)
    with pytest.raises(ValueError, match="delta"):
        SoftmaxUser(delta=-1.0)


def test_queries_and_answers() -> None:
    assert PreferenceQuery(2, 5).pair == frozenset({2, 5})
    assert WeakComparisonQuery(2, 5).response_set == ("a", "b", "equal")
    assert as_answers([(0, 1, "a"), Answer(1, 2, "skip")], 3) == [
        Answer(0, 1, "a"),
        Answer(1, 2, "skip"),
    ]
    with pytest.raises(ValueError, match="Answer 1 names trajectory 3"):
        as_answers([(0, 1, "a"), (0, 3, "b")], 3)
    with pytest.raises(ValueError, match="with itself"):
        as_answers([(1, 1, "a")], 3)
    with pytest.raises(ValueError, match="choice 'maybe'"):
        as_answers([(0, 1, "maybe")], 3)
