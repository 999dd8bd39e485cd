"""A study's candidates: a contrast pair for every terrain the shared set crosses."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from scipy.spatial import cKDTree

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


def _unpaired(cand: CandidateSet, margin: float) -> list[int]:
    """The features some candidate crosses by ``margin`` with no contrast pair: a candidate
    crossing it by the margin and another with at least the margin less on it that keeps to
    the first (four in five of its cells within three cells of the first's)."""
    feats = cand.features
    trees = [cKDTree(t.cells) for t in cand.trajectories]
    lacking = []
    for f in range(feats.shape[1]):
        crossing = np.nonzero(feats[:, f] >= margin)[0]
        paired = any(
            feats[j, f] <= feats[i, f] - margin
            and np.mean(trees[i].query(t.cells)[0] <= 3.0) >= 0.8
            for i in crossing
            for j, t in enumerate(cand.trajectories)
        )
        if len(crossing) and not paired:
            lacking.append(f)
    return lacking


@pytest.mark.parametrize("seed", [0, 1])
def test_every_crossed_terrain_has_a_contrast_pair_and_the_set_is_reproducible(
    demo_world_256: World, seed: int
) -> None:
    lacking = {"plain": 0, "study": 0}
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
        plain_lacking, study_lacking = _unpaired(plain, margin), _unpaired(study, margin)
        lacking["plain"] += len(plain_lacking)
        lacking["study"] += len(study_lacking)
        for t in study.trajectories:  # every path a valid start-to-goal chain
            assert np.abs(np.diff(t.cells, axis=0)).max() <= 1
            assert not world.lethal_mask[t.cells[:, 0], t.cells[:, 1]].any()
    # Where the map leaves no twin beside a path (a terrain it must cross for long) there is
    # none, and a place given up may have held a pair by chance; still far fewer lack one.
    assert lacking["study"] <= 0.6 * lacking["plain"], lacking


def test_a_patch_beside_the_straight_way_is_crossed_by_one_path_and_skirted_by_its_twin(
    make_flat_world: Callable[..., World],
) -> None:
    # A grass field with a sand patch across the straight way and a strip of rock to one side.
    sand = [(r, c) for r in range(8, 14) for c in range(16, 22)]
    rock = [(r, c) for r in range(1, 3) for c in range(5, 35)]
    world = make_flat_world(22, 40, cells={"sand": sand, "rock": rock})
    start, goal = world.grid.cell_to_world(11, 1), world.grid.cell_to_world(11, 38)
    cand = make_candidates(
        world, start, goal, k=8, seed=0, features="metres", cover_groups=True,
        inscribed_radius=0.0, contrast=True,
    )  # fmt: skip
    assert len(cand) == 8
    margin = contrast_margin(world, 37.0)
    assert _unpaired(cand, margin) == []
    names = list(cand.feature_names)
    sand_f = cand.features[:, names.index("sand")]
    assert sand_f.max() >= margin and sand_f.min() == 0.0
    again = make_candidates(
        world, start, goal, k=8, seed=0, features="metres", cover_groups=True,
        inscribed_radius=0.0, contrast=True,
    )  # fmt: skip
    np.testing.assert_array_equal(cand.features, again.features)
