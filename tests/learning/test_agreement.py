"""Agreement between annotators: Krippendorff's alpha on hand-computed cases, consistency, the matrix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.learning.agreement import (
    canonical,
    consistency,
    krippendorff_alpha,
    pair_units,
    pairwise_agreement,
    repeated_pairs,
)
from backend.learning.pooled import AnnotatorAnswers

# Krippendorff (2011), "Computing Krippendorff's Alpha-Reliability", section C: four coders,
# twelve units, nominal values 1..5 with missing data; alpha = 0.743 (113/152 exactly).
_N = None
TEXTBOOK = {
    "A": [1, 2, 3, 3, 2, 1, 4, 1, 2, _N, _N, _N],
    "B": [1, 2, 3, 3, 2, 2, 4, 1, 2, 5, _N, 3],
    "C": [_N, 3, 3, 3, 2, 3, 4, 2, 2, 5, 1, _N],
    "D": [1, 2, 3, 3, 2, 4, 4, 1, 2, 5, 1, _N],
}


def test_alpha_of_krippendorffs_textbook_example() -> None:
    units = {u: [TEXTBOOK[c][u] for c in "ABCD"] for u in range(12)}
    alpha = krippendorff_alpha(units)
    assert alpha == pytest.approx(113 / 152, abs=1e-12)
    assert round(alpha, 3) == 0.743  # the figure the paper prints


def test_alpha_by_hand_on_two_units() -> None:
    # u1: (a, a), u2: (a, b): o_aa = 2, o_ab = o_ba = 1, n_a = 3, n_b = 1, n = 4;
    # alpha = 1 - (n - 1) * 2 / (2 * n_a * n_b) = 1 - 3 * 2 / 6 = 0.
    assert krippendorff_alpha({"u1": ["a", "a"], "u2": ["a", "b"]}) == 0.0
    # Three coders on one unit (x, x, y) and one unit (y, y): o_xx = 2/2, o_xy = o_yx = 2/2,
    # o_yy = 0 + 2/1; n_x = 2, n_y = 3, n = 5; D: 1 - 4 * 2 / (2 * 2 * 3) = 1/3.
    assert krippendorff_alpha({1: ["x", "x", "y"], 2: ["y", "y"]}) == pytest.approx(1 / 3)


def test_alpha_perfect_and_undefined() -> None:
    assert krippendorff_alpha({1: [0, 0], 2: [1, 1, 1], 3: [2, 2]}) == 1.0
    # Only one value anywhere: no expected disagreement; lone values pair with nothing.
    assert krippendorff_alpha({1: [0, 0], 2: [0, 0]}) is None
    assert krippendorff_alpha({1: [0], 2: [1, None]}) is None
    assert krippendorff_alpha({}) is None


def test_alpha_of_systematic_disagreement_is_negative() -> None:
    alpha = krippendorff_alpha({k: [k % 2, 1 - k % 2] for k in range(6)})
    assert alpha is not None and alpha < 0


def test_a_mirrored_pair_is_the_same_unit() -> None:
    assert canonical(4, 2, "a") == ((2, 4), 1)
    assert canonical(2, 4, "b") == ((2, 4), 1)
    assert canonical(4, 2, "equal") == ((2, 4), 2)
    with pytest.raises(ValueError, match="two candidates"):
        canonical(1, 1, "a")
    with pytest.raises(ValueError, match="choice"):
        canonical(1, 2, "maybe")
    one = AnnotatorAnswers.of("one", [(0, 1, "a"), (3, 2, "b")])
    two = AnnotatorAnswers.of("two", [(1, 0, "b"), (2, 3, "a")])
    units = pair_units([one, two])
    assert units == {(0, 1): [0, 0], (2, 3): [0, 0]}
    assert krippendorff_alpha(units) is None  # all the same value: alpha undefined
    three = AnnotatorAnswers.of("three", [(1, 0, "a"), (2, 3, "b")])
    assert krippendorff_alpha(pair_units([one, two, three])) == pytest.approx(
        krippendorff_alpha({1: [0, 0, 1], 2: [0, 0, 1]})
    )


def test_consistency_counts_repeats_with_their_sides_swapped() -> None:
    answers = [(0, 1, "a"), (2, 3, "b"), (1, 0, "b"), (3, 2, "b"), (4, 5, "equal"), (5, 4, 2)]
    assert repeated_pairs(answers) == [(0, 0), (1, 0), (2, 2)]
    assert consistency(answers) == pytest.approx(2 / 3)
    assert consistency([(0, 1, "a"), (1, 2, "b")]) is None
    # Skips are not answers; codes work as names do.
    assert consistency([(0, 1, 0), (0, 1, "skip"), (1, 0, 1)]) == 1.0
    ann = AnnotatorAnswers.of("x", [(0, 1, "a"), (1, 0, "a")])
    assert consistency(ann) == 0.0


def test_pairwise_agreement_on_shared_pairs_only() -> None:
    a = AnnotatorAnswers.of("a", [(0, 1, "a"), (1, 2, "a"), (3, 4, "equal")])
    b = AnnotatorAnswers.of("b", [(1, 0, "b"), (2, 1, "a"), (0, 1, "b")])  # a repeat: first counts
    c = AnnotatorAnswers.of("c", [(5, 6, "a")])
    m = pairwise_agreement([a, b, c])
    assert m.names == ("a", "b", "c")
    assert m.shared.tolist() == [[3, 2, 0], [2, 2, 0], [0, 0, 1]]
    assert m.agreement[0, 1] == m.agreement[1, 0] == 0.5
    assert np.diag(m.agreement).tolist() == [1.0, 1.0, 1.0]
    assert math.isnan(m.agreement[0, 2]) and math.isnan(m.agreement[1, 2])
