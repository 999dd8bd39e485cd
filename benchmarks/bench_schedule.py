"""The belief's sampler schedules against a long run's posterior, on person-like sessions.

Sessions of 30 answers (the person-like annotator of ``bench_people``, its target
point; the 512 m demo world and the Helsinki extract, ``--missions`` missions,
both modes) are recorded with the default learner. Their answers are then
replayed, answer by answer, into beliefs of the default learner with the fixed
schedule (every answer 20 burn-in + 2 x 25 iterations) and with the adaptive one
(:func:`backend.learning.belief.sampler_schedule`), each with two sampler seeds,
and compared at 5, 10, 20 and 30 answers with a reference posterior of the same
answers: 4,000 samples after 400 burn-in iterations from the prior, draws 40
apart. Printed per schedule and seed: the samples' mean, 90 % quantile and
spread of each centred log cost against the reference's (errors in reference
standard deviations, root mean square over features and sessions), the costs
planned with (:func:`~backend.learning.config.plan_costs`, mean absolute log
ratio), the sampler iterations per session and the reported ESS and acceptance.
The two seeds of one schedule differ by the sampler's noise alone.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CHECKPOINTS = (5, 10, 20, 30)
SEED_OFFSETS = (0, 7777)


def record(n_missions: int) -> list[tuple[str, Any, list[Any], int]]:
    """(mode, features, answers, seed) of the default learner's sessions."""
    from backend.evaluation.people import run_session
    from backend.learning.config import LearnerConfig
    from backend.learning.person import PersonNoise
    from benchmarks.bench_people import setups
    from benchmarks.common import WORLDS, load_world

    noise = PersonNoise(steepness=25.0, lapse=0.1, threshold=0.02)
    out = []
    for name in WORLDS:
        world = load_world(name, 512)
        if world is None:
            continue
        for m, pair in enumerate(setups(world, n_missions, 0)):
            for mode, setup in pair.items():
                last: dict[str, Any] = {}
                run_session(
                    setup, LearnerConfig.default(), noise, 1000 * m, candidates=15,
                    checkpoints=(30,), on_answer=lambda n, a, b, last=last: last.update(belief=b),
                )  # fmt: skip
                b = last["belief"]
                out.append((mode, np.array(b.features), b.answers, 1000 * m))
    return out


def centred_log_costs(samples: Any) -> tuple[Any, Any, Any]:
    lc = np.log(-np.asarray(samples))
    lc = lc - lc.mean(axis=1, keepdims=True)
    return lc.mean(axis=0), lc.std(axis=0), np.quantile(lc, 0.9, axis=0)


def main(argv: list[str]) -> int:
    from backend.learning.config import LearnerConfig, plan_costs
    from backend.learning.query import as_answers

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", type=int, default=3, help="missions per world")
    ns = parser.parse_args(argv)
    t0 = time.process_time()
    config = LearnerConfig.default()
    sessions = record(ns.missions)
    print(f"{len(sessions)} sessions of 30 answers recorded", flush=True)
    runs = [(s, off) for s in ("fixed", "adaptive") for off in SEED_OFFSETS]
    errs: dict[Any, dict[int, dict[str, list[Any]]]] = {
        r: {n: {"mean": [], "q90": [], "sd": [], "plan": []} for n in CHECKPOINTS} for r in runs
    }
    spent: dict[Any, list[int]] = {r: [] for r in runs}
    ess: dict[Any, list[float]] = {r: [] for r in runs}
    acceptance: dict[Any, list[float]] = {r: [] for r in runs}
    for mode, phi, answers, seed in sessions:
        nf = phi.shape[1]
        reference = {}
        for n in CHECKPOINTS:
            rb = config.belief(nf, seed=seed + 31337, n_samples=4000, mode=mode).update(phi, [])
            ev = rb.evidence(phi @ rb.basis, as_answers(answers[:n], len(phi)))
            state = rb._sample(rb._state, ev, n, burn_in=400, thin=40)
            assert state.draws is not None
            samples = state.draws.reshape(-1, state.draws.shape[-1]) @ rb.basis.T
            reference[n] = (*centred_log_costs(samples), plan_costs(samples, phi))
        for schedule, offset in runs:
            b = config.belief(nf, seed=seed + offset, mode=mode)
            b.schedule = schedule  # the default learner's belief, with either schedule
            b = b.update(phi, [])
            calls: list[int] = []
            for n in range(1, max(CHECKPOINTS) + 1):
                b = b.update(phi, answers[:n], pause=lambda calls=calls: calls.append(1))
                if n not in CHECKPOINTS:
                    continue
                m, sd, q = centred_log_costs(b.samples)
                rm, rsd, rq, rplan = reference[n]
                e = errs[(schedule, offset)][n]
                e["mean"].append((m - rm) / rsd)
                e["q90"].append((q - rq) / rsd)
                e["sd"].append(np.log(sd / rsd))
                e["plan"].append(np.abs(np.log(plan_costs(np.asarray(b.samples), phi) / rplan)))
            spent[(schedule, offset)].append(len(calls))
            ess[(schedule, offset)].append(b.ess)
            acceptance[(schedule, offset)].append(b.acceptance)
    for r in runs:
        parts = []
        for n in CHECKPOINTS:
            e = {k: np.concatenate(v) for k, v in errs[r][n].items()}
            rms = {k: float(np.sqrt((e[k] ** 2).mean())) for k in ("mean", "q90", "sd")}
            parts.append(
                f"{n}: mean {rms['mean']:.3f} q90 {rms['q90']:.3f} log-sd {rms['sd']:.3f} "
                f"plan {e['plan'].mean():.4f}"
            )
        print(
            f"{r[0]} schedule, seed +{r[1]}: {np.mean(spent[r]):.0f} iterations per session "
            f"(min {min(spent[r])}, max {max(spent[r])}); at 30 answers ESS {np.mean(ess[r]):.0f}, "
            f"acceptance {np.mean(acceptance[r]):.2f}; errors against the reference at "
            + " | ".join(parts),
            flush=True,
        )
    print(f"bench_schedule: {time.process_time() - t0:.0f} s of CPU")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
