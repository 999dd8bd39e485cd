"""Belief steps of small sessions for the worker tests: eight candidates, thesis features."""

from __future__ import annotations

import numpy as np

from backend.services.beliefs import BeliefStep, Selection

GROUPS = ("tree", "water", "road", "sand")
FEATURES = np.random.default_rng(5).dirichlet(np.ones(4), size=8)
PAIRS = [(i, j) for i in range(8) for j in range(i + 1, 8)]
CHOICES = ("a", "b", "equal")


def session_step(session: str, n: int) -> BeliefStep:
    """The step after the first ``n`` answers of session ``session`` (a, b, equal in turn)."""
    answers = tuple((i, j, CHOICES[k % 3]) for k, (i, j) in enumerate(PAIRS[:n]))
    return BeliefStep(
        session_id=session, features=FEATURES, answers=answers, seed=3, group_names=GROUPS,
        select=Selection.of("mutual_information", [a[:2] for a in answers], n),
    )  # fmt: skip
