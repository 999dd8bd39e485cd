"""IOC fit time on the 1280 x 1280 demo world (target: <= 60 s per fit).

The baseline, measured in the same run, is planning the demonstrations' own
start/goal pairs once on the full map with the planner: the ratio says how
many plans one fit costs.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
from common import verdict  # noqa: E402

from backend.ioc import fit_ioc  # noqa: E402
from backend.ioc.demonstrations import SimulatedDriver  # noqa: E402
from backend.planning import plan_cells  # noqa: E402
from backend.world.demo import demo_world  # noqa: E402

TARGET_S = 60.0


def main() -> None:
    world = demo_world(seed=0, size=1280)
    weights = np.array([-0.5, 0.4, -1.0, -0.2, -0.6, 0.3, 1.0])
    driver = SimulatedDriver(weights, noise=0.3, seed=0)
    cost = driver.cost_field(world)
    for n, lo, hi in ((5, 36.0, 45.0), (10, 80.0, 100.0), (5, 300.0, 400.0)):
        demos = driver.random_demonstrations(world, n, min_metres=lo, max_metres=hi)
        t0 = time.perf_counter()
        for d in demos:
            plan_cells(cost, tuple(d.cells[0]), tuple(d.cells[-1]))
        base = time.perf_counter() - t0
        t0 = time.perf_counter()
        fit = fit_ioc(world, [d.cells for d in demos], "traversability")
        took = time.perf_counter() - t0
        print(
            f"ioc fit 1280x1280, {n} demos of {lo:g}-{hi:g} m: {took:.1f} s "
            f"({fit.iterations} iterations, coarsening {max(fit.coarsening)}) "
            f"target <= {TARGET_S:g} s {verdict(took, TARGET_S)}; "
            f"{took / max(base, 1e-9):.0f}x planning their {n} paths ({base * 1000:.0f} ms)"
        )


if __name__ == "__main__":
    main()
