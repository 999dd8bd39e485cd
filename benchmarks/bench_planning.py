"""Planning benchmark: corner-to-corner global planning on the 1280 x 1280 demo world.

Figures, all in one run on the same grid and costs:

* ``plan_path`` end to end (Nav2 values -> per-metre costs -> padded grid ->
  search -> path), median of 15 runs; target <= 0.3 s.
* scikit-image's ``MCP_Geometric`` on the same per-metre costs (it uses the
  same step cost: length x mean of the two cells' costs), ``find_costs`` from
  the start until the goal is reached plus ``traceback``, median of 5; the
  ratio is its time over ours (target >= 5x). Its path cost must equal ours on
  the same graph (``corner_cutting=True``, as MCP has no corner rule) to 1e-9.
* the search alone on costs prepared once (the per-costmap state a caller may
  keep: the per-metre cost grid).
* numba: the first-call compile time (a fresh cache directory, in a child
  process) and the load time of the cached machine code in a new process.
* ``build_costmap`` for the same world (weights -> layers -> inflation).

Wall times are also given as CPU times: the machine is shared, and both
planners run on one thread.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.common import median_cpu_seconds, median_seconds, verdict  # noqa: E402

SIZE = 1280
PLAN_LIMIT_S = 0.3
SPEEDUP_TARGET = 5.0
COSTMAP_LIMIT_S = 1.0
COMPILE_LIMIT_S = 30.0
CACHED_LOAD_LIMIT_S = 1.0
WEIGHTS = {
    "tree_bush": 0.2,
    "building_sidewalk_wall_fence": -0.4,
    "water": -1.0,
    "sand": 0.1,
    "rock": -0.3,
    "grass": 0.5,
    "road": 1.0,
}

_WARM_SNIPPET = """
import time
t0 = time.perf_counter()
from backend.planning import warm_up
t1 = time.perf_counter()
warm_up()
print(time.perf_counter() - t1)
"""


def _child_warm_up(env: dict[str, str]) -> float:
    out = subprocess.run(
        [sys.executable, "-c", _WARM_SNIPPET],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return float(out.stdout.strip().splitlines()[-1])


def _corner_cells(passable: np.ndarray) -> tuple[tuple[int, int], tuple[int, int]]:
    """The passable cells nearest the top-left and bottom-right corners."""
    free = np.argwhere(passable)
    h, w = passable.shape
    s = free[np.abs(free).sum(axis=1).argmin()]
    g = free[np.abs(free - [h - 1, w - 1]).sum(axis=1).argmin()]
    return (int(s[0]), int(s[1])), (int(g[0]), int(g[1]))


def main() -> int:
    from skimage.graph import MCP_Geometric

    from backend.planning import build_costmap, plan_cells, plan_path, travel_cost, warm_up
    from backend.world.demo import demo_world

    # numba: compile into an empty cache, then load from the project's cache
    with tempfile.TemporaryDirectory() as cache_dir:
        compile_s = _child_warm_up({**os.environ, "NUMBA_CACHE_DIR": cache_dir})
    warm_up()  # make sure the project's own cache is filled
    cached_s = _child_warm_up(dict(os.environ))

    t0 = time.perf_counter()
    world = demo_world(seed=0, size=SIZE)
    world_s = time.perf_counter() - t0
    costmap_s = median_seconds(lambda: build_costmap(world, traversability=WEIGHTS), repeat=3)
    costmap = build_costmap(world, traversability=WEIGHTS)
    per_metre = travel_cost(costmap.values)
    start, goal = _corner_cells(np.isfinite(per_metre))
    start_xy = world.grid.cell_to_world(*start)
    goal_xy = world.grid.cell_to_world(*goal)

    ours_s = median_seconds(lambda: plan_path(costmap, start_xy, goal_xy), repeat=15)
    path = plan_path(costmap, start_xy, goal_xy)
    search_s = median_seconds(lambda: plan_cells(per_metre, start, goal), repeat=15)
    _, same_graph_cost = plan_cells(per_metre, start, goal, corner_cutting=True)

    def mcp() -> float:
        m = MCP_Geometric(per_metre, fully_connected=True)
        costs, _ = m.find_costs([start], [goal])
        m.traceback(goal)
        return float(costs[goal])

    mcp_cost = mcp()
    mcp_s = median_seconds(mcp, repeat=5, warmup=0)
    ours_cpu = median_cpu_seconds(lambda: plan_path(costmap, start_xy, goal_xy), repeat=15)
    mcp_cpu = median_cpu_seconds(mcp, repeat=5, warmup=0)
    rel = abs(mcp_cost - same_graph_cost) / mcp_cost

    print(
        f"demo world {SIZE} x {SIZE} built in {world_s:.2f} s; corner to corner {start} -> {goal}, "
        f"path {len(path.cells)} cells, {path.length_m:.0f} m"
    )
    print(
        f"plan_path end to end: {ours_s:.3f} s median (target <= {PLAN_LIMIT_S} s) "
        f"{verdict(ours_s, PLAN_LIMIT_S)}"
    )
    ratio = mcp_s / ours_s
    print(
        f"skimage MCP_Geometric same grid and costs: {mcp_s:.3f} s median; ours is {ratio:.1f}x faster "
        f"(target >= {SPEEDUP_TARGET:g}x) {'ok' if ratio >= SPEEDUP_TARGET else 'OVER'}"
    )
    print(
        f"the same two in CPU time (less load noise): ours {ours_cpu:.3f} s, MCP {mcp_cpu:.3f} s, "
        f"{mcp_cpu / ours_cpu:.1f}x (target >= {SPEEDUP_TARGET:g}x) "
        f"{'ok' if mcp_cpu / ours_cpu >= SPEEDUP_TARGET else 'OVER'}"
    )
    print(
        f"path cost on MCP's graph: ours {same_graph_cost:.6f}, MCP {mcp_cost:.6f}, relative "
        f"difference {rel:.1e} (target <= 1e-9) {verdict(rel, 1e-9)}; without corner cutting "
        f"(the default) {path.cost:.6f}"
    )
    print(
        f"search alone on a prepared cost grid (per-costmap state): {search_s:.3f} s median "
        f"(target <= {PLAN_LIMIT_S} s) {verdict(search_s, PLAN_LIMIT_S)}"
    )
    print(
        f"numba first-call compile (empty cache): {compile_s:.2f} s (target <= {COMPILE_LIMIT_S:g} s) "
        f"{verdict(compile_s, COMPILE_LIMIT_S)}; cached load in a new process: {cached_s:.2f} s "
        f"(target <= {CACHED_LOAD_LIMIT_S:g} s) {verdict(cached_s, CACHED_LOAD_LIMIT_S)}"
    )
    print(
        f"build_costmap {SIZE} x {SIZE} (traversability + lethal + inflation): {costmap_s:.3f} s median "
        f"(target <= {COSTMAP_LIMIT_S:g} s) {verdict(costmap_s, COSTMAP_LIMIT_S)}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
