"""Viewer benchmark: building and serialising a query's 3D scene for the 1280 x 1280 demo world.

A query's recording is built on the first request for it, so its build time is
what an annotator waits for on a new pair. The figure is the wall time of
``record_query_scene`` (terrain mesh, object boxes, both trajectories, markers,
the replay, viser's serialisation and compression) for a pair of concealment
candidates across the map; the file size is what the browser downloads. The baseline, measured in
the same run, is compressing the world's raw label and elevation arrays with
zstd at viser's level (12): the ratio says what the scene costs above moving
that much data through the compressor on this machine.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.common import median_seconds, verdict  # noqa: E402

BUILD_LIMIT_S = 1.0
SIZE_LIMIT_MB = 3.0
SIZE = 1280


def main() -> int:
    import zstandard

    from backend.learning.candidates import free_point_near
    from backend.world.demo import demo_world
    from viewer.pair import candidate_pair
    from viewer.scene import QueryScene, clear_ground_cache, record_query_scene

    world = demo_world(seed=0, size=SIZE)
    x_min, x_max, y_min, y_max = world.grid.extent
    span_x, span_y = x_max - x_min, y_max - y_min
    start = free_point_near(world, (x_min + 0.12 * span_x, y_min + 0.15 * span_y))
    goal = free_point_near(world, (x_min + 0.85 * span_x, y_min + 0.86 * span_y))
    t0 = time.perf_counter()
    adversary = (x_min + 0.55 * span_x, y_min + 0.45 * span_y)
    pair = candidate_pair(world, start, goal, adversary=adversary, k=6)
    a, b = pair.a, pair.b
    plan_s = time.perf_counter() - t0
    query = QueryScene(
        world=world,
        start=start,
        goal=goal,
        adversary=(x_min + 0.55 * span_x, y_min + 0.45 * span_y),
        a=a,
        b=b,
    )

    def cold() -> bytes:
        # A new world's first query: nothing of its ground is cached yet.
        clear_ground_cache()
        return record_query_scene(query)

    data = cold()
    build_s = median_seconds(cold, repeat=5, warmup=1)
    warm_s = median_seconds(lambda: record_query_scene(query), repeat=5, warmup=1)
    raw = world.labels.tobytes() + world.elevation.tobytes()
    compressor = zstandard.ZstdCompressor(level=12, threads=-1)
    base_s = median_seconds(lambda: compressor.compress(raw), repeat=5, warmup=1)
    size_mb = len(data) / 1e6

    print(
        f"world {SIZE} x {SIZE}, paths of {len(a)} and {len(b)} points (the most different 2 of {pair.n_candidates} concealment candidates, made in {plan_s:.1f} s, not timed)"
    )
    print(
        f"query scene build + serialise (new world): {build_s:.3f} s (target <= {BUILD_LIMIT_S:g} s) "
        f"{verdict(build_s, BUILD_LIMIT_S)}; baseline zstd of the raw arrays {base_s:.3f} s, "
        f"ratio {build_s / base_s:.1f}x"
    )
    print(f"query scene of a world whose ground is cached (its later queries): {warm_s:.3f} s")
    print(
        f"recording size: {size_mb:.2f} MB (target <= {SIZE_LIMIT_MB:g} MB) {verdict(size_mb, SIZE_LIMIT_MB)}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
