"""Line-of-sight benchmark: the whole-map sweep on the 1280 x 1280 demo world.

Figures, all in one run, one adversary near the centre, all groups:

* ``visibility`` (the sweep, cache bypassed), median of 5; target <= 0.5 s.
* the brute-force exact caster on 20,000 random cells of the same map (full-length
  segments, unlike a crop around the adversary), its per-cell time scaled to the whole
  map; the ratio is that estimate over the sweep's time. On the same cells: how often the
  sweep agrees with it (visible, and gamma per (cell, group)), and how often the rule
  "visible only if every ray through the cell says so" would.
* numba: the sweep's first-call compile time (an empty cache, in a child process) and
  the load time of the cached machine code in a new process.
* when ``gdal_viewshed`` (GDAL) is installed: its time on the surface raster (elevation
  + object height) and its agreement with our sweep and with the exact caster on the
  same question (targets above that surface); and both against the exact caster on
  the 256 x 256 demo world with 5 random adversaries, every cell.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.common import median_seconds, verdict  # noqa: E402

SIZE = 1280
SWEEP_LIMIT_S = 0.5
N_SAMPLED = 20_000


def _gdal_viewshed(
    world: Any, point: tuple[float, float], eye: float, target: float
) -> tuple[Any, float]:
    """gdal_viewshed on the surface raster (no curvature correction): (visible (H, W), median s)."""
    import rasterio
    from rasterio.transform import from_origin

    h, w = world.shape
    ox, oy = world.origin
    transform = from_origin(ox, oy + h * world.resolution, world.resolution, world.resolution)
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "surface.tif", Path(tmp) / "viewshed.tif"
        with rasterio.open(
            src, "w", driver="GTiff", height=h, width=w, count=1, dtype="float32",
            crs="EPSG:3857", transform=transform,
        ) as ds:  # fmt: skip
            ds.write(world.surface, 1)
        cmd = [
            "gdal_viewshed", "-q", "-ox", f"{point[0]}", "-oy", f"{point[1]}",
            "-oz", f"{eye}", "-tz", f"{target}", "-cc", "0", "-vv", "1", "-iv", "0", "-ov", "0",
            str(src), str(dst),
        ]  # fmt: skip
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
        with rasterio.open(dst) as ds:
            return ds.read(1) > 0, float(np.median(times))


_WARM = "import time; t0 = time.perf_counter(); import backend.sight as s; s.warm_up(); print(time.perf_counter() - t0)"


def _child_warm_up(env: dict[str, str]) -> float:
    out = subprocess.run(
        [sys.executable, "-c", _WARM], cwd=ROOT, env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def _gdal_on_small_world() -> str:
    """GDAL and our sweep against the exact caster: 256 x 256 demo, 5 adversaries, every cell."""
    from backend.sight import exact_cells, visibility
    from backend.world.demo import demo_world

    world = demo_world(seed=1, size=256)
    world = world.replace(elevation=world.surface, object_height=np.zeros(world.shape, np.float32))
    h, w = world.shape
    rows, cols = np.mgrid[0:h, 0:w]
    cells = np.stack([rows.ravel(), cols.ravel()], axis=1)
    rng = np.random.default_rng(2024)
    gdal_agree, ours_agree = [], []
    for _ in range(5):
        point = world.grid.cell_to_world(*(int(v) for v in rng.integers(0, (h, w))))
        gdal_visible, _ = _gdal_viewshed(world, point, 1.5, 1.0)
        truth = exact_cells(world, point, cells)[0].reshape(h, w)
        gdal_agree.append(np.mean(gdal_visible == truth))
        ours_agree.append(np.mean(visibility(world, point, cache=None).visible == truth))
    return (
        "on the 256 x 256 demo surface, 5 random adversaries, every cell, against the exact "
        f"caster: GDAL {100 * np.mean(gdal_agree):.2f}% (worst {100 * min(gdal_agree):.2f}%), "
        f"ours {100 * np.mean(ours_agree):.2f}% (worst {100 * min(ours_agree):.2f}%)"
    )


def main() -> int:
    from backend.sight import Observer, SightParams, exact_cells, visibility
    from backend.sight.viewshed import sweep
    from backend.world.demo import demo_world

    world = demo_world(seed=0, size=SIZE)
    h, w = world.shape
    point = world.grid.cell_to_world(h // 2, w // 2)
    params = SightParams()

    vis = visibility(world, point, cache=None)  # loads the compiled walk
    cpu0 = time.process_time()
    sweep_s = median_seconds(lambda: visibility(world, point, cache=None), repeat=5, warmup=0)
    cpu_s = (time.process_time() - cpu0) / 5  # CPU time per run: what the machine's load hides
    print(
        f"visibility (sweep) {SIZE} x {SIZE}, {world.n_groups} groups, adversary at "
        f"[{point[0]:g}, {point[1]:g}]: {sweep_s:.3f} s median of 5 (target <= {SWEEP_LIMIT_S} s) "
        f"{verdict(sweep_s, SWEEP_LIMIT_S)}, {cpu_s:.3f} s of CPU per run; visible "
        f"{100 * vis.visible_fraction:.2f}% of cells"
    )

    rng = np.random.default_rng(0)
    flat = rng.choice(h * w, N_SAMPLED, replace=False)
    cells = np.stack([flat // w, flat % w], axis=1)
    t0 = time.perf_counter()
    ex_visible, ex_gamma = exact_cells(world, point, cells)
    exact_s = time.perf_counter() - t0
    full_s = exact_s / N_SAMPLED * h * w
    ratio = full_s / sweep_s
    print(
        f"brute-force exact caster on {N_SAMPLED} random cells: {exact_s:.2f} s, "
        f"{1e6 * exact_s / N_SAMPLED:.1f} us/cell -> {full_s:.0f} s for the whole map; "
        f"the sweep is {ratio:.0f}x faster"
    )
    at = (cells[:, 0], cells[:, 1])
    agree_visible = float(np.mean(vis.visible[at] == ex_visible))
    agree_gamma = float(np.mean(vis.gamma[at] == ex_gamma))
    every, _ = sweep(world, Observer.place(world, point, params), rule="every")
    agree_every = float(np.mean(every[at] == ex_visible))
    # Most cells are hidden; also the agreement where either caster says "seen" (or "concealed").
    either = vis.visible[at] | ex_visible
    either_every = every[at] | ex_visible
    either_gamma = (vis.gamma[at] > 0) | (ex_gamma > 0)
    print(
        f"agreement with the exact caster on those cells: visible {100 * agree_visible:.2f}% "
        f"(target >= 98.5%) {'ok' if agree_visible >= 0.985 else 'OVER'}, gamma "
        f"{100 * agree_gamma:.2f}% of (cell, group) (target >= 98%) "
        f"{'ok' if agree_gamma >= 0.98 else 'OVER'}; where either says seen: "
        f"{100 * np.mean(vis.visible[at][either] == ex_visible[either]):.1f}% of "
        f"{either.sum()} cells; where either says concealed: "
        f"{100 * np.mean(vis.gamma[at][either_gamma] == ex_gamma[either_gamma]):.1f}% of "
        f"{either_gamma.sum()} pairs"
    )
    print(
        f"the every-ray rule instead of the nearest ray: visible {100 * agree_every:.2f}%, "
        f"where either says seen {100 * np.mean(every[at][either_every] == ex_visible[either_every]):.1f}%"
    )

    with tempfile.TemporaryDirectory() as cache_dir:
        compile_s = _child_warm_up({**os.environ, "NUMBA_CACHE_DIR": cache_dir})
    cached_s = _child_warm_up(dict(os.environ))
    print(
        f"numba: first call with an empty cache (compile) {compile_s:.2f} s; import + load of "
        f"the cached sweep in a new process {cached_s:.2f} s"
    )

    if shutil.which("gdal_viewshed") and importlib.util.find_spec("rasterio"):
        # GDAL has one raster: targets stand on the surface. Ask our casters the same question.
        on_surface = world.replace(
            elevation=world.surface, object_height=np.zeros(world.shape, np.float32)
        )
        same = visibility(on_surface, point, cache=None)
        same_s = median_seconds(lambda: visibility(on_surface, point, cache=None), repeat=3)
        gdal_visible, gdal_s = _gdal_viewshed(world, point, params.eye_height, params.target_height)
        truth, _ = exact_cells(on_surface, point, cells)
        print(
            f"gdal_viewshed on the surface raster: {gdal_s:.3f} s median of 3 incl. GeoTIFF I/O "
            f"(our sweep on the same surface {same_s:.3f} s); visible share GDAL "
            f"{100 * gdal_visible.mean():.2f}%, ours {100 * same.visible.mean():.2f}%; "
            f"GDAL agrees with ours on {100 * np.mean(gdal_visible == same.visible):.2f}% of cells; "
            f"against the exact caster on the {N_SAMPLED} cells: GDAL "
            f"{100 * np.mean(gdal_visible[at] == truth):.2f}%, ours "
            f"{100 * np.mean(same.visible[at] == truth):.2f}%"
        )
        print(_gdal_on_small_world())
    else:
        print("gdal_viewshed: not installed (apt-get install gdal-bin; rasterio), not compared")
    return 0


if __name__ == "__main__":
    sys.exit(main())
