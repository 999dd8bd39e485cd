"""CPU time of one session belief step, this checkout beside another one, step for step.

A labelling session's step is :meth:`SamplingBelief.update` with the default learner
(``LearnerConfig.default()``: metres features, the relative model, rationality and margin
inferred, lapse 0.1, 1,000 samples) from the belief after ``n - 1`` answers to the one after
``n``, on 15 candidates of 8 features. Each checkout runs in a process of its own
(``--serve``), and the two take their steps in turn, one step each at a time (the order
alternating), so that the two see the machine in the same states: its speed changes within
minutes with the other work on it. Printed: per number of answers, the median
``time.process_time`` of a step in each checkout and the median of the paired ratios.

    python benchmarks/bench_update_cpu.py --other ../main --reps 15
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ANSWERS = (5, 15, 30)
K, G = 15, 8


def serve() -> None:
    """Answer each line ``n`` on stdin with the CPU seconds of one step to ``n`` answers."""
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
    before = {n: config.belief(G, seed=5).update(phi, answers[: n - 1]) for n in ANSWERS}
    for n in ANSWERS:
        before[n].update(phi, answers[:n])  # the first run of each size untimed
    print("ready", flush=True)
    for line in sys.stdin:
        n = int(line)
        t0 = time.process_time()
        before[n].update(phi, answers[:n])
        print(time.process_time() - t0, flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--other", type=Path, help="the checkout to compare with (e.g. main)")
    ap.add_argument("--reps", type=int, default=15, help="steps per checkout and n")
    ap.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serve:
        serve()
        return 0
    roots = {"this": ROOT} | ({"other": args.other.resolve()} if args.other else {})
    procs: dict[str, Any] = {}
    for name, root in roots.items():
        procs[name] = subprocess.Popen(
            [sys.executable, str(ROOT / "benchmarks" / "bench_update_cpu.py"), "--serve"],
            env=dict(os.environ, PYTHONPATH=str(root)), cwd=root, text=True,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        )  # fmt: skip
    for p in procs.values():
        assert p.stdout.readline().strip() == "ready"
    cpu: dict[tuple[str, int], list[float]] = {(k, n): [] for k in procs for n in ANSWERS}
    names = list(procs)
    for rep in range(args.reps):
        for n in ANSWERS:
            for name in names if rep % 2 == 0 else names[::-1]:
                procs[name].stdin.write(f"{n}\n")
                procs[name].stdin.flush()
                cpu[name, n].append(float(procs[name].stdout.readline()))
    for p in procs.values():
        p.stdin.close()
        p.wait()
    for n in ANSWERS:
        med = {k: statistics.median(cpu[k, n]) for k in procs}
        line = f"{n:2d} answers: " + "  ".join(f"{k} {1e3 * s:5.1f} ms" for k, s in med.items())
        if "other" in procs:
            pairs = [o / t for t, o in zip(cpu["this", n], cpu["other", n], strict=True)]
            line += f"  other/this: paired median {statistics.median(pairs):.2f}x"
            line += f" (quartiles {' '.join(f'{q:.2f}' for q in statistics.quantiles(pairs))})"
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
