"""How far a study's annotators agree: Krippendorff's alpha, consistency, pairwise agreement.

A pair of candidates may be shown as (i, j) to one annotator and as (j, i) to
another (the sides are a coin), so every answer is first *mirror-normalised*:
the unit is the unordered pair ``(min, max)`` and the value says which of the
two was preferred (:func:`canonical`): 0 the lower index, 1 the higher, 2
"about equal".

- :func:`krippendorff_alpha`: Krippendorff's alpha for nominal data
  (Krippendorff, "Computing Krippendorff's Alpha-Reliability", 2011): one minus
  the observed over the expected disagreement, from the coincidence matrix of
  the values within units; 1 is perfect agreement, 0 agreement by chance.
- :func:`consistency`: the share of an annotator's repeated pairs answered as
  the first time.
- :func:`pairwise_agreement`: annotator by annotator, the share of their shared
  pairs on which they gave the same (normalised) answer.

An annotator's value for a pair is their first answer to it; later answers to
the same pair are repeats, which :func:`consistency` measures.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from backend.learning.pooled import CHOICE_NAMES, AnnotatorAnswers

Pair = tuple[int, int]


def _code(choice: int | str) -> int:
    if isinstance(choice, str):
        if choice not in CHOICE_NAMES:
            raise ValueError(f"A choice is one of {', '.join(CHOICE_NAMES)}; got {choice!r}.")
        return CHOICE_NAMES.index(choice)
    code = int(choice)
    if code not in (0, 1, 2):
        raise ValueError(f"A choice is 0 (a), 1 (b) or 2 (equal); got {choice!r}.")
    return code


def canonical(a: int, b: int, choice: int | str) -> tuple[Pair, int]:
    """The answer ``choice`` to the pair shown as (A = ``a``, B = ``b``), mirror-normalised.

    Returns ``((lo, hi), value)`` with value 0 when ``lo`` was preferred, 1 when
    ``hi`` was, 2 for "about equal".

    Examples
    --------
    >>> canonical(3, 1, "a"), canonical(1, 3, "b"), canonical(3, 1, 2)
    (((1, 3), 1), ((1, 3), 1), ((1, 3), 2))
    """
    a, b = int(a), int(b)
    if a == b:
        raise ValueError(f"A pair compares two candidates; got ({a}, {b}).")
    code = _code(choice)
    if code == 2 or a < b:
        return (min(a, b), max(a, b)), code
    return (b, a), 1 - code


def _answers(
    answers: AnnotatorAnswers | Sequence[tuple[int, int, int | str]],
) -> list[tuple[int, int, int | str]]:
    if isinstance(answers, AnnotatorAnswers):
        return [
            (int(a), int(b), int(c))
            for (a, b), c in zip(answers.pairs, answers.choices, strict=True)
        ]
    return [(int(a), int(b), c) for a, b, c in answers if c != "skip"]


def first_values(
    answers: AnnotatorAnswers | Sequence[tuple[int, int, int | str]],
) -> dict[Pair, int]:
    """One annotator's normalised value for each pair they answered (their first answer to it)."""
    out: dict[Pair, int] = {}
    for a, b, c in _answers(answers):
        key, value = canonical(a, b, c)
        out.setdefault(key, value)
    return out


def pair_units(annotators: Sequence[AnnotatorAnswers]) -> dict[Pair, list[int]]:
    """The units of :func:`krippendorff_alpha`: per pair, every annotator's normalised value."""
    units: dict[Pair, list[int]] = {}
    for ann in annotators:
        for key, value in first_values(ann).items():
            units.setdefault(key, []).append(value)
    return dict(sorted(units.items()))


def krippendorff_alpha(units: Mapping[Hashable, Sequence[Hashable]]) -> float | None:
    """Krippendorff's alpha for nominal values.

    Parameters
    ----------
    units
        Per unit (e.g. a mirror-normalised pair, :func:`pair_units`), the values
        the annotators who judged it gave (one each; None entries are missing).

    Returns
    -------
    ``1 - D_o / D_e``; None when it is undefined: fewer than two values in any
    unit (nothing pairable), or a single value everywhere (no expected
    disagreement).

    Examples
    --------
    >>> krippendorff_alpha({"u1": ["a", "a"], "u2": ["a", "b"]})
    0.0
    >>> krippendorff_alpha({"u1": [0, 0, 0], "u2": [1, 1], "u3": [2, 2]})
    1.0
    """
    values: list[Hashable] = []
    pairable: list[list[Hashable]] = []
    for raw in units.values():
        got = [v for v in raw if v is not None]
        if len(got) >= 2:
            pairable.append(got)
            values += got
    if not pairable:
        return None
    kinds = sorted(set(values), key=repr)
    index = {v: k for k, v in enumerate(kinds)}
    o = np.zeros((len(kinds), len(kinds)))
    for got in pairable:
        counts = np.bincount([index[v] for v in got], minlength=len(kinds)).astype(np.float64)
        # Ordered pairs of values from different annotators, each unit weighing 1 / (m - 1).
        o += (np.outer(counts, counts) - np.diag(counts)) / (len(got) - 1)
    n_c = o.sum(axis=1)
    n = float(n_c.sum())
    observed = float(o.sum() - np.trace(o))
    expected = float(n_c.sum() ** 2 - (n_c**2).sum())
    if expected <= 0:
        return None
    return float(1.0 - (n - 1.0) * observed / expected)


def repeated_pairs(
    answers: AnnotatorAnswers | Sequence[tuple[int, int, int | str]],
) -> list[tuple[int, int]]:
    """Per answer to a pair answered before: (first value, this value), mirror-normalised."""
    first: dict[Pair, int] = {}
    out = []
    for a, b, c in _answers(answers):
        key, value = canonical(a, b, c)
        if key in first:
            out.append((first[key], value))
        else:
            first[key] = value
    return out


def consistency(
    answers: AnnotatorAnswers | Sequence[tuple[int, int, int | str]],
) -> float | None:
    """The share of an annotator's repeated pairs answered as the first time (None: no repeat).

    ``answers`` are one annotator's ``(a, b, choice)`` in the order given (an
    :class:`AnnotatorAnswers` or tuples, skips ignored); a pair shown again with
    its sides swapped counts as the same pair.

    Examples
    --------
    >>> consistency([(0, 1, "a"), (2, 3, "b"), (1, 0, "b"), (3, 2, "b")])
    0.5
    """
    pairs = repeated_pairs(answers)
    if not pairs:
        return None
    return float(np.mean([x == y for x, y in pairs]))


@dataclass(frozen=True)
class AgreementMatrix:
    """Annotator-by-annotator agreement on the pairs they both answered."""

    names: tuple[str, ...]
    agreement: NDArray[np.float64]
    """(J, J) share of shared pairs with the same normalised answer (NaN: none shared; 1 on the diagonal)."""
    shared: NDArray[np.int64]
    """(J, J) how many pairs both answered (the diagonal: how many the annotator answered)."""


def pairwise_agreement(annotators: Sequence[AnnotatorAnswers]) -> AgreementMatrix:
    """The agreement matrix of ``annotators`` (first answers, mirror-normalised).

    Examples
    --------
    >>> a = AnnotatorAnswers.of("a", [(0, 1, "a"), (1, 2, "a")])
    >>> b = AnnotatorAnswers.of("b", [(1, 0, "b"), (2, 1, "a")])
    >>> m = pairwise_agreement([a, b])
    >>> m.agreement[0, 1].item(), m.shared[0, 1].item()
    (0.5, 2)
    """
    values = [first_values(a) for a in annotators]
    j_n = len(annotators)
    agree = np.full((j_n, j_n), np.nan)
    shared = np.zeros((j_n, j_n), np.int64)
    for p in range(j_n):
        shared[p, p] = len(values[p])
        agree[p, p] = 1.0 if values[p] else np.nan
        for q in range(p + 1, j_n):
            common = values[p].keys() & values[q].keys()
            shared[p, q] = shared[q, p] = len(common)
            if common:
                share = float(np.mean([values[p][k] == values[q][k] for k in common]))
                agree[p, q] = agree[q, p] = share
    return AgreementMatrix(tuple(a.name for a in annotators), agree, shared)
