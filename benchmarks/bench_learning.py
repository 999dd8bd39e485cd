"""Preference-learning benchmark: how fast the weights are learned, and how fast the machinery runs.

Learning (the 256 x 256 demo world, seed 1): for 5 seeds, a start, goal (and
adversary) drawn from the seed, 40 candidates, a simulated expert of
rationality 30 on the unit-norm weights below, 30 answers chosen by mutual
information and, separately, at random. The belief is the default one
(beta 20, delta 0.5: it does not know the expert's rationality). Printed: the
mean over seeds of the alignment (cosine of the posterior mean and the truth,
mean-centred for traversability) after each answer 1..30 and APReL's metric
(the mean over samples of their cosine with the truth); targets: >= 0.95 after
30 answers with mutual information, and mutual information ahead of random at
10, 20 and 30 answers.

Speed, each beside a plain loop implementation of the same formula as APReL
computes it (one Python call per pair and per sample), timed on a subset and
scaled:

* selecting the best pair among 200 candidates (19,900 pairs) with 1,000 and
  with 100 belief samples (weak comparisons, three outcomes); targets 300 ms
  and 50 ms median;
* one belief update after 100 answers (warm-started from the belief after 99),
  with its effective sample size; targets 200 ms median and ESS >= 500; the
  baseline is one Metropolis-Hastings chain in Python with APReL's schedule
  (burn-in 200, thin 20) for 1,000 samples;
* 40 candidates on the 1280 x 1280 demo world; target 10 s; the baseline is
  the same generation planning every attempt at full resolution.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.common import median_seconds, verdict  # noqa: E402

SIZE = 256
K = 40
SEEDS = range(5)
QUERIES = 30
EXPERT_BETA = 30.0
ALIGNMENT_TARGET = 0.95
SELECT_1000_LIMIT_S = 0.3
SELECT_100_LIMIT_S = 0.05
UPDATE_LIMIT_S = 0.2
ESS_TARGET = 500
CANDIDATES_LIMIT_S = 10.0

# The expert's taste: roads and grass are good going, water and rock bad (traversability);
# trees and buildings hide best, then rock and terrain (concealment). Water never hides
# anything (it has no height), so its concealment weight is 0.
TRUE_WEIGHTS = {
    "traversability": {
        "tree_bush": -0.2,
        "building_sidewalk_wall_fence": 0.3,
        "water": -0.8,
        "sand": 0.0,
        "rock": -0.4,
        "grass": 0.4,
        "road": 0.7,
    },
    "concealment": {
        "tree_bush": 0.8,
        "building_sidewalk_wall_fence": 0.6,
        "water": 0.0,
        "sand": 0.05,
        "rock": 0.3,
        "grass": 0.1,
        "road": 0.0,
    },
}


def true_vector(world, mode: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    from backend.learning.alignment import unit_weights

    return unit_weights(np.array([TRUE_WEIGHTS[mode][g] for g in world.group_names]), mode)


def scenario(world, mode: str, seed: int):  # type: ignore[no-untyped-def]
    """Start, goal and (for concealment) gamma drawn from ``seed``."""
    from backend.learning.candidates import free_point_near
    from backend.sight import visibility

    rng = np.random.default_rng([seed, 101])
    x0, x1, y0, y1 = world.grid.extent
    while True:
        a = rng.uniform(0.1, 0.9, 2)
        b = rng.uniform(0.1, 0.9, 2)
        start = free_point_near(world, [x0 + a[0] * (x1 - x0), y0 + a[1] * (y1 - y0)])
        goal = free_point_near(world, [x0 + b[0] * (x1 - x0), y0 + b[1] * (y1 - y0)])
        if math.dist(start, goal) >= 0.5 * (x1 - x0):
            break
    gamma = None
    if mode == "concealment":
        mid = rng.uniform(0.35, 0.65, 2)
        gamma = visibility(world, [x0 + mid[0] * (x1 - x0), y0 + mid[1] * (y1 - y0)]).gamma
    return start, goal, gamma


def learning(world) -> None:  # type: ignore[no-untyped-def]
    from backend.learning import SamplingBelief, SimulatedExpert, make_candidates, simulate_session

    for mode in ("traversability", "concealment"):
        true = true_vector(world, mode)
        print(
            f"{mode}: expert beta {EXPERT_BETA:g}, true weights "
            + ", ".join(f"{g}={w:+.3f}" for g, w in zip(world.group_names, true, strict=True))
        )
        curves: dict[str, list[list[float]]] = {"mutual_information": [], "random": []}
        apprel: dict[str, list[list[float]]] = {"mutual_information": [], "random": []}
        t0 = time.perf_counter()
        for seed in SEEDS:
            start, goal, gamma = scenario(world, mode, seed)
            cands = make_candidates(world, start, goal, k=K, seed=seed, mode=mode, gamma=gamma)
            for acq in curves:
                expert = SimulatedExpert(true, beta=EXPERT_BETA, mode=mode, seed=seed)
                rec = simulate_session(
                    cands.features,
                    expert,
                    queries=QUERIES,
                    acquisition=acq,
                    belief=SamplingBelief(world.n_groups, seed=seed),
                    seed=seed,
                )
                curves[acq].append(rec.alignment)
                apprel[acq].append(rec.sample_alignment)
        elapsed = time.perf_counter() - t0
        mean = {a: np.mean(c, axis=0) for a, c in curves.items()}
        mean_apprel = {a: np.mean(c, axis=0) for a, c in apprel.items()}
        for acq in curves:
            print(f"  {acq:<18} alignment 1..{QUERIES}: " + " ".join(f"{v:.3f}" for v in mean[acq]))
            print(
                f"  {acq:<18} APReL metric 1..{QUERIES}: "
                + " ".join(f"{v:.3f}" for v in mean_apprel[acq])
            )
        final = float(mean["mutual_information"][-1])
        print(
            f"{mode}: alignment after {QUERIES} answers with mutual information {final:.3f} "
            f"(APReL metric {mean_apprel['mutual_information'][-1]:.3f}; random "
            f"{mean['random'][-1]:.3f}), mean of {len(SEEDS)} seeds, {K} candidates "
            f"(target >= {ALIGNMENT_TARGET}) {'ok' if final >= ALIGNMENT_TARGET else 'OVER'}"
        )
        checks = [
            (n, float(mean["mutual_information"][n - 1]), float(mean["random"][n - 1]))
            for n in (10, 20, 30)
        ]
        beats = all(mi > rnd for _, mi, rnd in checks)
        print(
            f"{mode}: mutual information vs random at "
            + ", ".join(f"{n}: {mi:.3f} vs {rnd:.3f}" for n, mi, rnd in checks)
            + f" (target: ahead at all three) {'ok' if beats else 'OVER'}; "
            f"{len(SEEDS)} seeds x 2 sessions in {elapsed:.1f} s"
        )


def loop_mutual_information(
    utilities: np.ndarray, pairs: list[tuple[int, int]], delta: float
) -> list[float]:
    """APReL's way: one user-model call per pair and per sample."""
    from backend.learning import SoftmaxUser

    user = SoftmaxUser(beta=1.0, delta=delta)
    out = []
    m = utilities.shape[0]
    for i, j in pairs:
        probs = np.array(
            [user.response_probabilities(utilities[s, i] - utilities[s, j]) for s in range(m)]
        )
        out.append(float(np.sum(probs * np.log(m * probs / probs.sum(axis=0))) / m))
    return out


def selection_speed() -> None:
    from backend.learning import SamplingBelief, SimulatedExpert, select_query
    from backend.learning.acquisition import pair_indices

    rng = np.random.default_rng(0)
    g, k = 7, 200
    phi = rng.dirichlet(np.ones(g), size=k)
    true = rng.standard_normal(g)
    expert = SimulatedExpert(true / np.linalg.norm(true), beta=EXPERT_BETA, seed=0)
    answers = []
    for _ in range(20):
        i, j = (int(x) for x in rng.choice(k, 2, replace=False))
        answers.append((i, j, expert.answer(phi[i], phi[j])))
    n_pairs = k * (k - 1) // 2
    pi, pj = pair_indices(k)
    for m, limit, subset in ((1000, SELECT_1000_LIMIT_S, 8), (100, SELECT_100_LIMIT_S, 40)):
        belief = SamplingBelief(g, seed=0, n_samples=m).update(phi, answers)
        ours = median_seconds(lambda b=belief: select_query(phi, b), repeat=7)
        u = belief.utilities(phi)
        pairs = [(int(pi[p]), int(pj[p])) for p in range(subset)]
        t0 = time.perf_counter()
        loop_mutual_information(u, pairs, belief.user.delta)
        loop_s = (time.perf_counter() - t0) / subset * n_pairs
        print(
            f"select among {k} candidates ({n_pairs} pairs), {m} samples: {1000 * ours:.1f} ms median "
            f"(target <= {1000 * limit:g} ms) {verdict(ours, limit)}; per-pair loop "
            f"{loop_s:.1f} s (scaled from {subset} pairs), {loop_s / ours:.0f}x slower"
        )


def loop_mh(phi: np.ndarray, answers: list, iterations: int, beta: float, delta: float) -> None:
    """One Metropolis-Hastings chain in Python, likelihood answer by answer (APReL's way)."""
    from backend.learning import SoftmaxUser

    user = SoftmaxUser(beta=beta, delta=delta)
    rng = np.random.default_rng(0)

    def loglik(w: np.ndarray) -> float:
        return float(
            sum(user.loglikelihood(beta * float((phi[i] - phi[j]) @ w), c) for i, j, c in answers)
        )

    w = rng.standard_normal(phi.shape[1])
    w /= np.linalg.norm(w)
    ll = loglik(w)
    for _ in range(iterations):
        prop = w + 0.1 * rng.standard_normal(w.size)
        prop /= np.linalg.norm(prop)
        lp = loglik(prop)
        if math.log(rng.random()) < lp - ll:
            w, ll = prop, lp


def update_speed(world) -> None:  # type: ignore[no-untyped-def]
    from backend.learning import SamplingBelief, SimulatedExpert, make_candidates

    mode = "traversability"
    start, goal, _ = scenario(world, mode, 0)
    phi = make_candidates(world, start, goal, k=K, seed=0).features
    expert = SimulatedExpert(true_vector(world, mode), beta=EXPERT_BETA, seed=0)
    rng = np.random.default_rng(1)
    answers = []
    for _ in range(100):
        i, j = (int(x) for x in rng.choice(K, 2, replace=False))
        answers.append((i, j, expert.answer(phi[i], phi[j])))
    before = SamplingBelief(world.n_groups, seed=0).update(phi, answers[:99])
    after = before.update(phi, answers)
    ours = median_seconds(lambda: before.update(phi, answers), repeat=7)
    apprel_iterations = 200 + 20 * 1000
    timed = 300
    t0 = time.perf_counter()
    loop_mh(phi, answers, timed, before.user.beta, before.user.delta)
    loop_s = (time.perf_counter() - t0) / timed * apprel_iterations
    print(
        f"belief update after 100 answers ({before.n_samples} samples, {before.n_chains} chains): "
        f"{1000 * ours:.1f} ms median (target <= {1000 * UPDATE_LIMIT_S:g} ms) "
        f"{verdict(ours, UPDATE_LIMIT_S)}; ESS {after.ess:.0f} (target >= {ESS_TARGET}) "
        f"{'ok' if after.ess >= ESS_TARGET else 'OVER'}; acceptance {after.acceptance:.2f}; "
        f"single Python chain (burn-in 200, thin 20, 1000 samples) {loop_s:.1f} s "
        f"(scaled from {timed} iterations), {loop_s / ours:.0f}x slower"
    )


def candidate_speed() -> None:
    from backend.learning import make_candidates
    from backend.learning.candidates import free_point_near
    from backend.world.demo import demo_world

    world = demo_world(seed=0, size=1280)
    x0, x1, y0, y1 = world.grid.extent
    start = free_point_near(world, [x0 + 0.1 * (x1 - x0), y0 + 0.1 * (y1 - y0)])
    goal = free_point_near(world, [x0 + 0.9 * (x1 - x0), y0 + 0.9 * (y1 - y0)])
    made = make_candidates(world, start, goal, k=K, seed=0)
    ours = median_seconds(
        lambda: make_candidates(world, start, goal, k=K, seed=0), repeat=3, warmup=0
    )
    few = 5
    t0 = time.perf_counter()
    plain = make_candidates(world, start, goal, k=few, seed=0, coarse_cells=4096)
    plain_s = (time.perf_counter() - t0) / max(plain.attempts, 1) * made.attempts
    print(
        f"{K} candidates on the 1280 x 1280 demo world ({math.dist(start, goal):.0f} m apart): "
        f"{ours:.2f} s median, {len(made)} made in {made.attempts} attempts "
        f"(target <= {CANDIDATES_LIMIT_S:g} s) {verdict(ours, CANDIDATES_LIMIT_S)}; planning at "
        f"full resolution {plain_s:.1f} s (scaled from {plain.attempts} attempts), "
        f"{plain_s / ours:.1f}x slower"
    )


def main() -> int:
    from backend.world.demo import demo_world

    world = demo_world(seed=1, size=SIZE)
    learning(world)
    selection_speed()
    update_speed(world)
    candidate_speed()
    return 0


if __name__ == "__main__":
    sys.exit(main())
