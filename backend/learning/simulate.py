"""A labelling session run against a simulated expert: the thesis's Algorithm 1 in a loop.

Select the most informative unasked pair, ask the expert, add the answer, update
the belief; record the alignment with the expert's true weights after every
answer. Used by ``stealthnav simulate``, the learning benchmark, the tests and
the evaluation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.learning.alignment import alignment, sample_alignment
from backend.learning.belief import SamplingBelief
from backend.learning.expert import SimulatedExpert
from backend.learning.optimizer import select_query
from backend.learning.query import Answer


@dataclass
class SimulationRecord:
    """What happened in a simulated session, answer by answer."""

    answers: list[Answer] = field(default_factory=list)
    alignment: list[float] = field(default_factory=list)
    """Cosine of the belief's mean and the true weights after each answer."""
    sample_alignment: list[float] = field(default_factory=list)
    """APReL's metric (mean cosine of the samples) after each answer."""
    belief: SamplingBelief | None = None
    """The final belief."""


def simulate_session(
    features: ArrayLike,
    expert: SimulatedExpert,
    *,
    queries: int = 30,
    acquisition: str = "mutual_information",
    belief: SamplingBelief | None = None,
    seed: int = 0,
    on_answer: Callable[[int, Answer, SamplingBelief, float], None] | None = None,
) -> SimulationRecord:
    """Ask ``queries`` pairs of the (K, G) candidates' ``features`` to ``expert``.

    Parameters
    ----------
    belief
        The starting belief (default: a fresh :class:`SamplingBelief` with ``seed``).
    on_answer
        Called after each answer with (n, answer, belief, alignment), e.g. to
        print progress.

    Stops early, without error, once every pair has been asked.
    """
    phi: NDArray[np.float64] = np.asarray(features, dtype=np.float64)
    if belief is None:
        belief = SamplingBelief(phi.shape[1], seed=seed)
    belief = belief.update(phi, [])
    record = SimulationRecord()
    asked: set[frozenset[int]] = set()
    n_pairs = phi.shape[0] * (phi.shape[0] - 1) // 2
    rng = np.random.default_rng([seed, 11])
    for n in range(1, min(queries, n_pairs) + 1):
        i, j = select_query(phi, belief, acquisition=acquisition, asked=asked, rng=rng)
        asked.add(frozenset((i, j)))
        answer = Answer(i, j, expert.answer(phi[i], phi[j]))
        record.answers.append(answer)
        belief = belief.update(phi, record.answers)
        record.alignment.append(alignment(belief.mean, expert.weights, expert.mode))
        record.sample_alignment.append(
            sample_alignment(belief.samples, expert.weights, expert.mode)
        )
        if on_answer is not None:
            on_answer(n, answer, belief, record.alignment[-1])
    record.belief = belief
    return record
