"""A study's candidates: a contrast pair for every terrain the shared set barely crosses."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from backend.evaluation.experiment import EvaluationConfig, sample_missions
from backend.learning.candidates import CandidateSet, contrast_margin, make_candidates
from backend.world import World


def _missions(world: World) -> list[Any]:
    cfg = EvaluationConfig(mission_min_m=60.0, mission_max_m=150.0, margin_m=30.0)
    return list(sample_missions(world, 4, np.random.default_rng([0, 404]), cfg))


def _make(world: World, start: Any, goal: Any, seed: int, contrast: bool) -> CandidateSet:
    return make_candidates(
        world, start, goal, k=15, seed=seed, features="metres", cover_groups=True,
        contrast=contrast,
    )  # fmt: skip


def _priced(cand: CandidateSet, margin: float) -> list[int]:
    """The features some candidate crosses by ``margin`` that have neither a second candidate
    crossing them by the margin nor a twin: a candidate with at least the margin less on
    them that keeps (on most of its cells) to the one crossing them most."""
    feats = cand.features
    lacking = []
    for f in range(feats.shape[1]):
        crossing = np.nonzero(feats[:, f] >= margin)[0]
        if len(crossing) == 0 or len(crossing) >= 2:
            continue
        top = int(crossing[0])
        on_top = {tuple(c) for c in cand.trajectories[top].cells.tolist()}
        twins = [
            j
            for j, t in enumerate(cand.trajectories)
            if feats[j, f] <= feats[top, f] - margin
            and np.mean([tuple(c) in on_top for c in t.cells.tolist()]) >= 0.5
        ]
        if not twins:
            lacking.append(f)
    return lacking


@pytest.mark.parametrize("seed", [0, 1])
def test_every_barely_crossed_terrain_gets_a_twin_and_the_set_is_reproducible(
    demo_world_256: World, seed: int
) -> None:
    exercised = 0
    for mission in _missions(demo_world_256):
        world = demo_world_256.crop(*mission.box)
        start, goal = mission.start, mission.goal
        plain = _make(world, start, goal, seed, contrast=False)
        study = _make(world, start, goal, seed, contrast=True)
        again = _make(world, start, goal, seed, contrast=True)
        assert len(study) == len(plain)  # within the same k
        for a, b in zip(study.trajectories, again.trajectories, strict=True):
            np.testing.assert_array_equal(a.cells, b.cells)
        cells_apart = np.hypot(*np.subtract(goal, start)) / world.resolution
        margin = contrast_margin(world, cells_apart)
        exercised += len(_priced(plain, margin))
        assert _priced(study, margin) == []
        for t in study.trajectories:  # every path a valid start-to-goal chain
            assert np.abs(np.diff(t.cells, axis=0)).max() <= 1
            assert not world.lethal_mask[t.cells[:, 0], t.cells[:, 1]].any()
    # The plain sets leave some terrain without a pair that prices it, or this shows nothing.
    assert exercised > 0
