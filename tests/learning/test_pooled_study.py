"""The pooled model on a recorded study: a mutual-information arm whose careful answers are close calls."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from backend.learning.alignment import alignment
from backend.learning.config import LearnerConfig
from backend.learning.pooled import AnnotatorAnswers, fit_naive, fit_pooled

STUDY = Path(__file__).parent / "data" / "concealment_study.json"


@pytest.fixture(scope="module")
def study() -> dict:
    return json.loads(STUDY.read_text())


def _annotators(study: dict) -> list[AnnotatorAnswers]:
    return [
        AnnotatorAnswers(a["name"], np.array(a["pairs"]), np.array(a["choices"]))
        for a in study["annotators"]
    ]


def test_the_careful_annotators_of_close_calls_are_trusted(study: dict) -> None:
    """Mutual information asks close pairs, so careful answers look noisy; the fit must not
    settle on "everyone answers at random" (the weights would then be the prior's)."""
    phi, cfg = np.array(study["features"]), LearnerConfig.default()
    keep = np.array(study["informed"])
    truth = np.array(study["true_weights"])[keep]
    anns = _annotators(study)
    naive = fit_naive(phi, anns, cfg, seed=study["seed"], mode=study["mode"], individual=False)
    for seed in (study["seed"], 7):
        m = fit_pooled(phi, anns, cfg, seed=seed, mode=study["mode"], individual=False)
        careless = {a["name"] for a in study["annotators"] if a["careless"]}
        assert min(r for n, r in m.reliability.items() if n not in careless) > 0.9
        assert max(m.reliability[n] for n in careless) < 0.2
        pooled = alignment(m.weights[keep], truth, "concealment")
        assert pooled > alignment(naive.weights[keep], truth, "concealment") - 0.01
        assert pooled > 0.9


@pytest.mark.parametrize("n", [12, 16, 20])
def test_with_few_answers_the_random_clicker_is_trusted_least(study: dict, n: int) -> None:
    phi, cfg = np.array(study["features"]), LearnerConfig.default()
    anns = [AnnotatorAnswers(a.name, a.pairs[:n], a.choices[:n]) for a in _annotators(study)]
    careless = {a["name"] for a in study["annotators"] if a["careless"]}
    m = fit_pooled(phi, anns, cfg, seed=study["seed"], mode=study["mode"], individual=False)
    careful = [r for name, r in m.reliability.items() if name not in careless]
    assert max(m.reliability[name] for name in careless) < min(careful)
    assert min(careful) > 0.9
