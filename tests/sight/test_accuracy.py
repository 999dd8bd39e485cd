"""The sweep against the brute-force caster on the 256 x 256 demo world (the accuracy target).

Five adversaries at seeded random cells. The exact traversal is evaluated on every cell of
the map; the dense sampling (every 0.25 cell) on 20,000 random cells per adversary.
"""

from __future__ import annotations

import numpy as np
import pytest

from backend.sight import Observer, SightParams, exact_cells, visibility
from backend.sight.viewshed import sweep
from backend.world import World

N_ADVERSARIES = 5
N_SAMPLED = 20_000


@pytest.mark.slow
def test_sweep_agrees_with_the_brute_force_caster(demo_world_256: World) -> None:
    world = demo_world_256
    h, w = world.shape
    rng = np.random.default_rng(2024)
    rows, cols = np.mgrid[0:h, 0:w]
    every_cell = np.stack([rows.ravel(), cols.ravel()], axis=1)
    visible_agree, gamma_agree, every_ray_visible_agree = [], [], []
    for _ in range(N_ADVERSARIES):
        cell = tuple(int(v) for v in rng.integers(0, (h, w)))
        point = world.grid.cell_to_world(*cell)
        vis = visibility(world, point, cache=None)
        ex_vis, ex_gamma = exact_cells(world, point, every_cell)
        ex_vis, ex_gamma = ex_vis.reshape(h, w), ex_gamma.reshape(h, w, -1)
        visible_agree.append(np.mean(vis.visible == ex_vis))
        gamma_agree.append(np.mean(vis.gamma == ex_gamma))

        sample = every_cell[rng.choice(h * w, N_SAMPLED, replace=False)]
        s_vis, s_gamma = exact_cells(world, point, sample, step=0.25)
        at = (sample[:, 0], sample[:, 1])
        assert np.mean(vis.visible[at] == s_vis) >= 0.985
        assert np.mean(vis.gamma[at] == s_gamma) >= 0.98

        # The rule the sweep does not use ("visible only if every ray through the cell says so").
        every_visible, _ = sweep(world, Observer.place(world, point, SightParams()), rule="every")
        every_ray_visible_agree.append(np.mean(every_visible == ex_vis))

    assert min(visible_agree) >= 0.985, visible_agree
    assert min(gamma_agree) >= 0.98, gamma_agree
    # The nearest-ray rule is the more accurate of the two (why the sweep uses it).
    assert np.mean(visible_agree) > np.mean(every_ray_visible_agree)
