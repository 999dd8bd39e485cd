"""Demo world generation at 1280 x 1280 (targets: <= 3 s median, peak memory <= 500 MB).

Time is the median of 5 runs after a warm-up. Peak memory is measured in a fresh
subprocess that only builds the world: its maximum resident set size (the whole
process, interpreter and libraries included) and, separately, tracemalloc's peak
of what the generation itself allocated. The baseline, measured in the same run,
is one Euclidean distance transform of a 1280 x 1280 mask with nearest-point
indices (scipy's, the costliest primitive the generator uses, four times), so
the ratio says how many such passes the whole world costs on this machine.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from common import median_seconds, verdict  # noqa: E402
from scipy import ndimage  # noqa: E402

from backend.world import THESIS_CLASSES  # noqa: E402
from backend.world.demo import demo_world  # noqa: E402

SIZE = 1280
TIME_LIMIT_S = 3.0
MEMORY_LIMIT_MB = 500.0

_CHILD = """
import json, sys, tracemalloc
sys.path.insert(0, {root!r})
import numpy, scipy.ndimage, scipy.fft  # imports are not the generator's memory
from backend.world.demo import demo_world


def high_water_kb():
    # VmHWM belongs to this process's own address space (getrusage's maxrss can carry
    # the parent's figure across fork and exec).
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    return 0


before = high_water_kb()
tracemalloc.start()
w = demo_world(seed=3, size={size})
current, peak = tracemalloc.get_traced_memory()
tracemalloc.stop()
print(json.dumps({{"peak_traced": peak, "max_rss_kb": high_water_kb(), "rss_before_kb": before}}))
"""


def _memory() -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, "-c", _CHILD.format(root=str(ROOT), size=SIZE)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    mem = _memory()  # first, while this process is still small
    mask = np.random.default_rng(0).uniform(size=(SIZE, SIZE)) > 0.001
    base = median_seconds(
        lambda: ndimage.distance_transform_edt(mask, return_indices=True), repeat=5
    )
    took = median_seconds(lambda: demo_world(seed=3, size=SIZE), repeat=5)
    print(
        f"demo world {SIZE}x{SIZE} generation: median {took:.2f} s of 5 "
        f"target <= {TIME_LIMIT_S:g} s {verdict(took, TIME_LIMIT_S)}; "
        f"{took / base:.1f}x one {SIZE}x{SIZE} distance transform ({base * 1000:.0f} ms)"
    )
    rss_mb = mem["max_rss_kb"] / 1024
    traced_mb = mem["peak_traced"] / 2**20
    print(
        f"demo world {SIZE}x{SIZE} peak memory: {rss_mb:.0f} MB process max RSS "
        f"(of which {mem['rss_before_kb'] / 1024:.0f} MB before generating), "
        f"{traced_mb:.0f} MB traced peak of the generation "
        f"target <= {MEMORY_LIMIT_MB:g} MB {verdict(rss_mb, MEMORY_LIMIT_MB)}"
    )
    w = demo_world(seed=3, size=SIZE)
    counts = np.bincount(w.labels.ravel(), minlength=len(w.classes))
    missing = [c for c in THESIS_CLASSES if counts[w.class_index(c)] == 0]
    print(
        f"demo world {SIZE}x{SIZE} seed 3: {25 - len(missing)} of the 25 thesis classes present "
        f"target 25 {'ok' if not missing else 'OVER (missing ' + ', '.join(missing) + ')'}"
    )


if __name__ == "__main__":
    main()
