"""Queries shown to the expert and the answers they give (APReL's query types).

A query names two candidate trajectories by their index in the candidate set.
A :class:`PreferenceQuery` has two informative outcomes, a
:class:`WeakComparisonQuery` three ("a", "b", "equal"); which one a session asks
follows from its user model (:attr:`SoftmaxUser.weak`). Every answer may also
be "skip", which is stored and informs nothing.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import NamedTuple

from backend.learning.user_model import CHOICES


class Answer(NamedTuple):
    """The expert's answer to the query (``i``, ``j``): ``choice`` in "a", "b", "equal", "skip".

    "a" means trajectory ``i`` was preferred, "b" trajectory ``j``. A plain tuple
    ``(i, j, choice)`` is accepted wherever an Answer is.
    """

    i: int
    j: int
    choice: str


@dataclass(frozen=True)
class PreferenceQuery:
    """Which of trajectories ``i`` (shown as A) and ``j`` (B) is better?"""

    i: int
    j: int
    response_set: tuple[str, ...] = ("a", "b")

    @property
    def pair(self) -> frozenset[int]:
        """The unordered pair, the key of the never-ask-twice rule."""
        return frozenset((self.i, self.j))


@dataclass(frozen=True)
class WeakComparisonQuery(PreferenceQuery):
    """Which of ``i`` and ``j`` is better, or are they about equal?"""

    response_set: tuple[str, ...] = ("a", "b", "equal")


def as_answers(answers: Iterable[Answer | tuple[int, int, str]], n_candidates: int) -> list[Answer]:
    """Validate answers against a candidate set of ``n_candidates`` trajectories.

    Raises
    ------
    ValueError
        For an index out of range, a trajectory compared with itself, or an
        unknown choice, naming the answer's position.
    """
    out: list[Answer] = []
    for n, raw in enumerate(answers):
        try:
            i, j, choice = raw
        except (TypeError, ValueError):
            raise ValueError(f"Answer {n} must be (i, j, choice); got {raw!r}.") from None
        if choice not in CHOICES:
            raise ValueError(
                f"Answer {n} has choice {choice!r}; it must be one of {', '.join(CHOICES)}."
            )
        i, j = int(i), int(j)
        for k in (i, j):
            if not 0 <= k < n_candidates:
                raise ValueError(
                    f"Answer {n} names trajectory {k}, but there are {n_candidates} "
                    f"candidates (0..{n_candidates - 1})."
                )
        if i == j:
            raise ValueError(f"Answer {n} compares trajectory {i} with itself.")
        out.append(Answer(i, j, str(choice)))
    return out
