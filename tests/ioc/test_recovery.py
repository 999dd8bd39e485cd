"""The simulated driver, and IOC recovering a known reward from its demonstrations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import zoom

from backend.ioc import IocError, fit_ioc
from backend.ioc.demonstrations import SimulatedDriver
from backend.planning import plan_cells
from backend.planning.costmap import build_costmap
from backend.planning.costs import travel_cost
from backend.world import World

GROUPS = ("grass", "road", "sand", "rock")
TRUE = np.array([0.3, 1.0, -0.4, -1.0])


def mean_centred_cosine(a: np.ndarray, b: np.ndarray) -> float:
    a = np.asarray(a, float) - np.mean(a)
    b = np.asarray(b, float) - np.mean(b)
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


def patch_world(seed: int, size: int = 30) -> World:
    """Quartiles of a smooth random field as grass, road, sand and rock patches."""
    rng = np.random.default_rng(seed)
    field = zoom(rng.random((size // 6, size // 6)), 6, order=1)
    labels = np.digitize(field, np.quantile(field, [0.25, 0.5, 0.75])).astype(np.uint8)
    return World(classes=GROUPS, labels=labels, groups={g: (g,) for g in GROUPS})


def test_driver_takes_the_known_optimal_path() -> None:
    # Sand everywhere but a road along the top row: the optimum goes up, along the road, down.
    labels = np.full((5, 12), 2, np.uint8)
    labels[0, :] = 1
    world = World(classes=GROUPS, labels=labels, groups={g: (g,) for g in GROUPS})
    demo = SimulatedDriver(TRUE).drive(world, (2, 0), (2, 11))
    assert demo.cells[0].tolist() == [2, 0] and demo.cells[-1].tolist() == [2, 11]
    assert set(demo.cells[2:-2, 0].tolist()) == {0}
    assert demo.seconds == pytest.approx(demo.metres / 1.5)
    np.testing.assert_allclose(demo.points, world.grid.cells_to_points(demo.cells))


def test_driver_noise_is_reproducible_and_changes_paths() -> None:
    world = patch_world(0, 36)
    a = SimulatedDriver(TRUE, noise=0.5, seed=3).random_demonstrations(world, 4)
    b = SimulatedDriver(TRUE, noise=0.5, seed=3).random_demonstrations(world, 4)
    assert all(np.array_equal(x.cells, y.cells) for x, y in zip(a, b, strict=True))
    exact = SimulatedDriver(TRUE, seed=3)
    differs = [
        not np.array_equal(exact.drive(world, tuple(x.cells[0]), tuple(x.cells[-1])).cells, x.cells)
        for x in a
    ]
    assert any(differs)
    assert all(x.metres >= 29.0 for x in a)  # at least the 30 m straight line, to a cell


def test_driver_rejects_bad_settings() -> None:
    with pytest.raises(IocError, match="noise"):
        SimulatedDriver(TRUE, noise=-1)
    with pytest.raises(IocError, match="mode"):
        SimulatedDriver(TRUE, mode="fast")
    world = patch_world(0)
    with pytest.raises(IocError, match="gamma"):
        SimulatedDriver(TRUE, mode="concealment").drive(world, (0, 0), (5, 5))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_ioc_recovers_the_true_reward_and_reproduces_the_demonstrations(seed: int) -> None:
    from backend.planning import modified_hausdorff

    world = patch_world(seed)
    demos = SimulatedDriver(TRUE, seed=seed).random_demonstrations(
        world, 8, min_metres=15, max_metres=30
    )
    fit = fit_ioc(world, [d.cells for d in demos], "traversability")
    assert fit.converged
    assert mean_centred_cosine(fit.weights, TRUE) >= 0.9

    # Its costmap is a mission costmap like any other: plan on it between the same ends.
    cost = travel_cost(build_costmap(world, traversability=fit.weights).values)
    distances = []
    for d in demos:
        cells, _ = plan_cells(cost, tuple(d.cells[0]), tuple(d.cells[-1]))
        distances.append(modified_hausdorff(cells, d.cells))
    assert float(np.mean(distances)) <= 2.0


def test_driver_starts_and_ends_only_where_allowed() -> None:
    world = patch_world(2, 36)
    allowed = np.zeros(world.shape, bool)
    allowed[:, :12] = True
    demos = SimulatedDriver(TRUE, seed=5).random_demonstrations(
        world, 3, min_metres=10, max_metres=20, allowed=allowed
    )
    for d in demos:
        assert d.cells[0, 1] < 12 and d.cells[-1, 1] < 12
    with pytest.raises(IocError, match="allowed"):
        SimulatedDriver(TRUE).random_demonstrations(world, 1, allowed=allowed[:5])
