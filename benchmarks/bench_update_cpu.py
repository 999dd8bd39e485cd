"""CPU time of one session belief step, this checkout beside another one, measured in turn.

A labelling session's step is :meth:`SamplingBelief.update` with the default learner
(``LearnerConfig.default()``: metres features, the relative model, rationality and margin
inferred, lapse 0.1, 1,000 samples) from the belief after ``n - 1`` answers to the one after
``n``, on 15 candidates of 8 features. Each configuration runs in a process of its own
(``--worker``), the two checkouts alternating, so that both see the machine in the same
states; printed: the median ``time.process_time`` of the step, per checkout and number of
answers, and their ratio.

    python benchmarks/bench_update_cpu.py --other ../main --reps 7
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ANSWERS = (5, 15, 30)
K, G = 15, 8


def worker(steps: int) -> dict[str, float]:
    """Median CPU seconds of a step at each of :data:`ANSWERS`, in this process."""
    import numpy as np

    from backend.learning import LearnerConfig, kernels

    kernels.warm_up()
    rng = np.random.default_rng(3)
    phi = rng.uniform(20.0, 400.0, size=(K, G))
    truth = rng.uniform(1.0, 8.0, size=G)
    cost = phi @ truth
    answers = []
    for _ in range(max(ANSWERS)):
        i, j = (int(v) for v in rng.choice(K, 2, replace=False))
        ratio = abs(np.log(cost[i] / cost[j]))
        choice = "equal" if ratio < 0.02 else ("a" if cost[i] < cost[j] else "b")
        answers.append((i, j, choice))
    config = LearnerConfig.default()
    out = {}
    for n in ANSWERS:
        before = config.belief(G, seed=5).update(phi, answers[: n - 1])
        times = []
        for _ in range(steps):
            t0 = time.process_time()
            before.update(phi, answers[:n])
            times.append(time.process_time() - t0)
        out[str(n)] = statistics.median(times)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other", type=Path, help="the checkout to compare with (e.g. main)")
    ap.add_argument("--reps", type=int, default=5, help="processes per checkout")
    ap.add_argument("--steps", type=int, default=5, help="steps timed per process and n")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(worker(args.steps)))
        return 0
    roots = {"this": ROOT} | ({"other": args.other.resolve()} if args.other else {})
    results: dict[str, list[dict[str, float]]] = {k: [] for k in roots}
    for rep in range(args.reps):
        for name, root in (roots.items() if rep % 2 == 0 else reversed(roots.items())):
            env = dict(os.environ, PYTHONPATH=str(root))
            run = subprocess.run(
                [sys.executable, str(ROOT / "benchmarks" / "bench_update_cpu.py"), "--worker",
                 "--steps", str(args.steps)],
                env=env, cwd=root, capture_output=True, text=True, check=True,
            )  # fmt: skip
            results[name].append(json.loads(run.stdout.strip().splitlines()[-1]))
    for n in ANSWERS:
        med = {k: statistics.median(r[str(n)] for r in v) for k, v in results.items()}
        line = f"{n:2d} answers: " + "  ".join(f"{k} {1e3 * s:6.1f} ms" for k, s in med.items())
        if "other" in med:
            line += f"  other/this {med['other'] / med['this']:.2f}x"
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
