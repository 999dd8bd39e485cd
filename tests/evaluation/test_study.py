"""A simulated study on a tiny world: shared candidates, conditions in turn, the careless found."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from backend.evaluation.experiment import EvaluationConfig, sample_missions
from backend.evaluation.study import (
    CARELESS,
    SimulatedStudy,
    StudyCondition,
    condition_curve,
    seed_alignments,
    simulate_study,
    study_figures,
)
from backend.learning.config import LearnerConfig
from backend.world import World

SMALL = EvaluationConfig(mission_min_m=25.0, mission_max_m=45.0, margin_m=10.0)
CONDITIONS = (
    StudyCondition("mi", replace(LearnerConfig.default(), acquisition="mutual_information")),
    StudyCondition("random", replace(LearnerConfig.default(), acquisition="random")),
)


@pytest.fixture(scope="module")
def study(demo_world_64: World) -> SimulatedStudy:
    [mission] = sample_missions(demo_world_64, 1, np.random.default_rng([0, 404]), SMALL)
    return simulate_study(
        demo_world_64, mission, 4, 1, CONDITIONS, n_candidates=6, n_answers=8, seed=2,
        belief_samples=200,
    )  # fmt: skip


def test_every_annotator_labels_the_same_candidates_in_their_condition(
    study: SimulatedStudy,
) -> None:
    assert [a.condition for a in study.annotators] == ["mi", "random", "mi", "random"]
    assert [a.careless for a in study.annotators] == [False, False, False, True]
    assert study.annotators[-1].noise == CARELESS
    k = study.features.shape[0]
    for a in study.annotators:
        assert 1 <= a.answers.n <= 8
        assert a.answers.pairs.max() < k
        # A session never asks a pair twice, whichever side it showed first.
        assert len({frozenset(p) for p in a.answers.pairs.tolist()}) == a.answers.n
        assert len(a.seconds) == a.answers.n and min(a.seconds) > 0
    # The sides are a coin: some pairs are shown with the higher index as A.
    pairs = np.concatenate([a.answers.pairs for a in study.annotators])
    assert (pairs[:, 0] > pairs[:, 1]).any() and (pairs[:, 0] < pairs[:, 1]).any()
    assert len(study.timeline) == sum(a.answers.n for a in study.annotators)
    assert study.timeline[0][0] == "annotator1" and study.timeline[1][0] == "annotator2"


def test_the_figures_set_the_pool_beside_each_annotator(study: SimulatedStudy) -> None:
    figures = study_figures(study)
    assert set(figures.individual) == {a.name for a in study.annotators}
    assert figures.careless == ("annotator4",)
    for f in (figures.pooled, figures.pooled_careful, figures.naive, *figures.individual.values()):
        assert -1.0 <= f.alignment <= 1.0
        assert f.score is None or f.score >= -1e-6  # no plan beats the person's own
    assert study.pooled.n_annotators == 4
    assert 0.0 <= min(figures.reliability.values()) <= max(figures.reliability.values()) <= 1.0
    curve = condition_curve(study, "mi", at=(2, 8))
    assert set(curve) == {2, 8}
    with pytest.raises(ValueError, match="condition"):
        condition_curve(study, "nobody")


def test_a_study_refuses_what_it_cannot_run(demo_world_64: World) -> None:
    [mission] = sample_missions(demo_world_64, 1, np.random.default_rng([0, 404]), SMALL)
    with pytest.raises(ValueError, match="careless"):
        simulate_study(demo_world_64, mission, 2, 3, CONDITIONS)
    thesis = StudyCondition("thesis", LearnerConfig.thesis())
    with pytest.raises(ValueError, match="other candidates"):
        simulate_study(demo_world_64, mission, 2, 0, (CONDITIONS[0], thesis))
    with pytest.raises(ValueError, match="name of its own"):
        simulate_study(demo_world_64, mission, 2, 0, (CONDITIONS[0], CONDITIONS[0]))


def test_refits_with_other_seeds_start_from_the_study_s_own(study: SimulatedStudy) -> None:
    spread = seed_alignments(study, 3)
    assert len(spread) == 3
    assert spread[0] == study_figures(study).pooled.alignment
    assert all(-1.0 <= a <= 1.0 for a in spread)
    assert seed_alignments(study, 3) == spread  # deterministic from answers and seed
    with pytest.raises(ValueError, match="at least 1"):
        seed_alignments(study, 0)
