"""SamplingBelief: reproducible, informed by answers, on the identifiable subspace."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import kendalltau

from backend.learning import SamplingBelief, SimulatedExpert, effective_sample_size
from backend.learning import belief as belief_module
from backend.learning.belief import importance_share, sampler_schedule
from backend.learning.query import Answer, as_answers

# Four trajectories over three groups, one-hot-mean features (rows sum to 1).
ONEHOT = np.array(
    [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.5, 0.5, 0.0],
    ]
)


def random_answers(phi: np.ndarray, expert: SimulatedExpert, n: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        i, j = (int(x) for x in rng.choice(len(phi), 2, replace=False))
        out.append((i, j, expert.answer(phi[i], phi[j])))
    return out


def test_prior_is_uniform_unit_vectors() -> None:
    b = SamplingBelief(4, seed=1, n_samples=400)
    assert b.samples.shape == (400, 4)
    assert np.allclose(np.linalg.norm(b.samples, axis=1), 1.0)
    assert b.convergence < 0.2
    assert b.ess == 400


def test_answers_move_the_belief_towards_the_preferred_group() -> None:
    b = SamplingBelief(3, seed=0, n_samples=300).update(
        ONEHOT, [(0, 1, "a")] * 6 + [(0, 2, "a")] * 6
    )
    assert np.argmax(b.mean) == 0
    assert np.linalg.norm(b.mean) == pytest.approx(1.0)
    assert 0.0 <= b.convergence <= 1.0
    assert b.n_answers == 12


def test_one_hot_features_give_centred_weights() -> None:
    b = SamplingBelief(3, seed=0, n_samples=200).update(ONEHOT, [(0, 1, "a")])
    assert b.centred
    assert np.allclose(b.samples.sum(axis=1), 0.0, atol=1e-12)
    assert b.uninformed_groups == ()
    assert b.rank == 2
    # Concealment-like features with no constant row sum are not centred.
    phi = np.array([[0.2, 0.1, 0.0], [0.0, 0.3, 0.5], [0.4, 0.4, 0.1]])
    assert not SamplingBelief(3, seed=0, n_samples=100).update(phi, []).centred
    # ...and APReL's whole-sphere sampling can be asked for.
    raw = SamplingBelief(3, seed=0, n_samples=100, identifiable=False).update(ONEHOT, [(0, 1, "a")])
    assert not raw.centred and raw.rank == 3


def test_a_group_in_no_candidate_is_reported_and_left_at_zero() -> None:
    phi = np.array([[0.5, 0.2, 0.0, 0.0], [0.0, 0.5, 0.3, 0.0], [0.4, 0.0, 0.5, 0.0]])
    b = SamplingBelief(4, seed=0, n_samples=200).update(phi, [(0, 1, "a"), (2, 1, "a")])
    assert b.uninformed_groups == (3,)
    assert np.allclose(b.samples[:, 3], 0.0, atol=1e-12)
    summary = b.summary(("tree", "grass", "sand", "rock"))
    assert summary["uninformed"] == ["rock"] and summary["centred"] is False


def test_identical_candidates_cannot_inform_anything() -> None:
    with pytest.raises(ValueError, match="same features"):
        SamplingBelief(2, seed=0).update(np.array([[0.5, 0.5], [0.5, 0.5]]), [])


def test_skip_changes_nothing_but_is_counted() -> None:
    base = SamplingBelief(3, seed=4, n_samples=200).update(ONEHOT, [(0, 1, "a")])
    skipped = base.update(ONEHOT, [(0, 1, "a"), (2, 3, "skip")])
    assert skipped.n_answers == 2
    assert np.array_equal(skipped.samples, base.samples)


def test_equal_answers_pull_the_two_rewards_together() -> None:
    phi = ONEHOT
    equal = SamplingBelief(3, seed=0, n_samples=500).update(phi, [(0, 1, "equal")] * 8)
    prior = SamplingBelief(3, seed=0, n_samples=500).update(phi, [])
    gap = lambda b: np.abs(b.samples @ (phi[0] - phi[1])).mean()  # noqa: E731
    assert gap(equal) < 0.5 * gap(prior)
    with pytest.raises(ValueError, match="delta > 0"):
        SamplingBelief(3, seed=0, delta=0.0).update(phi, [(0, 1, "equal")])


def test_belief_is_a_function_of_answers_and_seed() -> None:
    expert = SimulatedExpert([1.0, -0.5, -0.5], beta=20, seed=1)
    answers = random_answers(ONEHOT, expert, 12, seed=2)
    answers[5] = (answers[5][0], answers[5][1], "skip")
    step = SamplingBelief(3, seed=7, n_samples=200)
    for n in range(len(answers) + 1):
        step = step.update(ONEHOT, answers[:n])
    once = SamplingBelief(3, seed=7, n_samples=200).update(ONEHOT, answers)
    assert np.array_equal(step.samples, once.samples)
    assert np.array_equal(step.mean, once.mean)
    # Undo, then answer again: the same as never having undone.
    undone = once.update(ONEHOT, answers[:-1]).update(ONEHOT, answers)
    assert np.array_equal(undone.samples, once.samples)
    assert np.array_equal(
        once.update(ONEHOT, answers[:-1]).samples,
        SamplingBelief(3, seed=7, n_samples=200).update(ONEHOT, answers[:-1]).samples,
    )
    # Back to a prefix that ends in a skip, from a belief that has gone further.
    assert np.array_equal(
        once.update(ONEHOT, answers[:6]).samples,
        SamplingBelief(3, seed=7, n_samples=200).update(ONEHOT, answers[:6]).samples,
    )
    other = SamplingBelief(3, seed=8, n_samples=200).update(ONEHOT, answers)
    assert not np.array_equal(other.samples, once.samples)


def test_near_rational_expert_is_ranked_right() -> None:
    rng = np.random.default_rng(0)
    g = 5
    phi = rng.dirichlet(np.ones(g), size=25)
    true = np.array([0.6, 0.3, 0.0, -0.3, -0.6])
    expert = SimulatedExpert(true, beta=200.0, seed=0)
    b = SamplingBelief(g, seed=0, n_samples=300).update(
        phi, random_answers(phi, expert, 60, seed=1)
    )
    tau = kendalltau(b.mean, true).statistic
    assert tau == pytest.approx(1.0)
    assert b.convergence > 0.9


def test_inferring_beta_tells_a_careless_expert_from_a_careful_one() -> None:
    rng = np.random.default_rng(3)
    phi = rng.dirichlet(np.ones(3), size=20)
    true = np.array([1.0, 0.0, -1.0]) / np.sqrt(2)
    means = []
    for beta in (3.0, 100.0):
        answers = random_answers(phi, SimulatedExpert(true, beta=beta, seed=1), 40, seed=2)
        b = SamplingBelief(3, seed=0, n_samples=200, beta=20.0, infer_beta=True).update(
            phi, answers
        )
        means.append(float(np.exp(np.log(b.beta_samples).mean())))
    assert means[0] < 20.0 < means[1]


def test_effective_sample_size() -> None:
    rng = np.random.default_rng(0)
    iid = rng.standard_normal((4, 500, 2))
    assert effective_sample_size(iid) > 1500
    # Chains that never move after their start: four copies of each start.
    stuck = np.repeat(rng.standard_normal((1, 500, 2)), 4, axis=0)
    assert effective_sample_size(stuck) <= 500  # 500 distinct values


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 1000),
    k=st.integers(2, 6),
    onehot=st.booleans(),
    choices=st.lists(st.sampled_from(["a", "b", "equal", "skip"]), max_size=6),
)
def test_belief_invariants(seed: int, k: int, onehot: bool, choices: list[str]) -> None:
    rng = np.random.default_rng(seed)
    phi = rng.dirichlet(np.ones(4), size=k) if onehot else rng.random((k, 4))
    answers = []
    for c in choices:
        i, j = (int(x) for x in rng.choice(k, 2, replace=False))
        answers.append((i, j, c))
    b = SamplingBelief(4, seed=seed, n_samples=40).update(phi, answers)
    assert np.allclose(np.linalg.norm(b.samples, axis=1), 1.0)
    assert np.linalg.norm(b.mean) == pytest.approx(1.0)
    assert 0.0 <= b.convergence <= 1.0
    assert b.centred == onehot
    # Weights only vary where candidates differ.
    spread = np.ptp(phi, axis=0)
    assert np.allclose(b.samples[:, spread <= 1e-12], 0.0)
    assert b.n_answers == len(answers)


def test_a_belief_of_one_chain_still_moves() -> None:
    phi = np.random.default_rng(0).random((6, 3))
    b = SamplingBelief(3, seed=0, n_samples=2).update(phi, [(0, 1, "a"), (2, 3, "b")])
    assert b.n_chains == 1
    assert b.acceptance > 0.05


def test_two_candidates_leave_one_direction() -> None:
    phi = np.array([[0.7, 0.3], [0.2, 0.8]])
    b = SamplingBelief(2, seed=0, n_samples=200).update(phi, [(0, 1, "a")] * 5)
    assert b.rank == 1
    assert b.mean == pytest.approx([np.sqrt(0.5), -np.sqrt(0.5)])


def test_a_symmetric_belief_still_reports_a_unit_axis() -> None:
    # Two candidates judged about equal: the posterior is symmetric about 0 along
    # their one difference, so the samples' mean can cancel exactly.
    phi = np.array([[0.7, 0.3], [0.2, 0.8]])
    for seed in range(40):
        b = SamplingBelief(2, seed=seed, n_samples=40).update(phi, [(0, 1, "equal")])
        assert np.linalg.norm(b.mean) == pytest.approx(1.0)
        assert abs(abs(b.mean[0]) - np.sqrt(0.5)) < 1e-9


@pytest.mark.parametrize("relative", [False, True])
def test_a_sampler_run_may_wait_or_be_given_up_and_the_belief_is_the_same(relative: bool) -> None:
    """Speculation gives way to urgent work through ``pause``: waiting changes nothing, and
    an update given up leaves the belief it started from as it was."""
    phi = np.array([[1.0, 0.2, 0.1], [0.1, 1.0, 0.3], [0.4, 0.3, 1.0], [0.6, 0.6, 0.2]])
    answers = [(0, 1, "a"), (2, 1, "b"), (0, 3, "equal")]
    start = SamplingBelief(3, seed=2, n_samples=200, relative=relative, delta=0.2).update(
        phi, answers[:1]
    )
    calls: list[int] = []

    def slow() -> None:
        calls.append(1)
        if len(calls) % 20 == 0:
            time.sleep(0.001)

    waited = start.update(phi, answers, pause=slow)
    plain = start.update(phi, answers)
    # One call per sampler iteration of each of the two answers' runs.
    assert len(calls) == 2 * (start.burn_in + start.draws_per_chain * start.thin)
    assert np.array_equal(waited.samples, plain.samples)

    class GiveUp(Exception):
        pass

    def give_up() -> None:
        calls.append(1)
        if len(calls) > 5:
            raise GiveUp

    calls.clear()
    before = start.samples.copy()
    with pytest.raises(GiveUp):
        start.update(phi, answers, pause=give_up)
    assert start.n_answers == 1 and np.array_equal(start.samples, before)
    assert np.array_equal(start.update(phi, answers).samples, plain.samples)


@pytest.mark.parametrize("weak", [False, True])
def test_the_compiled_likelihood_gives_the_numpy_numbers_to_the_bit(
    weak: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    from backend.learning import belief as belief_module
    from backend.learning import kernels

    if not kernels.COMPILED_ROWS:
        pytest.skip("numpy's exp and log here are not the C library's: the numpy path runs")
    rng = np.random.default_rng(8)
    phi = rng.uniform(20.0, 120.0, size=(9, 4))
    answers = [(int(i), int(j), str(c)) for i, j, c in zip(
        rng.integers(0, 9, 24), rng.integers(0, 9, 24), rng.choice(["a", "b", "equal"] if weak else ["a", "b"], 24),
        strict=True) if i != j]  # fmt: skip
    kw = dict(relative=True, lapse=0.1, delta=0.05 if weak else 0.0, infer_beta=True)
    compiled = SamplingBelief(4, seed=1, n_samples=300, **kw).update(phi, answers)
    monkeypatch.setattr(belief_module, "COMPILED_ROWS", False)
    monkeypatch.setattr(belief_module, "COMPILED_SAMPLER", False)
    plain = SamplingBelief(4, seed=1, n_samples=300, **kw).update(phi, answers)
    assert np.array_equal(compiled.samples, plain.samples)
    assert np.array_equal(compiled.beta_samples, plain.beta_samples)


def test_the_adaptive_schedule_is_short_only_where_an_answer_moved_the_chains_little() -> None:
    full, short = (20, 25), (belief_module.SHORT_BURN_IN, belief_module.SHORT_THIN)
    alike = np.zeros(500)  # every chain explains the answer as well: the posterior stands
    split = np.where(np.arange(500) < 250, np.log(0.05), np.log(0.95))  # half the chains wrong
    assert sampler_schedule("adaptive", 20, 25, alike) == short
    assert sampler_schedule("adaptive", 20, 25, alike - 3.0) == short  # only ratios count
    assert sampler_schedule("adaptive", 20, 25, split) == full
    assert sampler_schedule("adaptive", 20, 25, None) == full  # chains from the prior
    assert sampler_schedule("adaptive", 20, 25, np.full(500, np.nan)) == full
    assert sampler_schedule("adaptive", 5, 3, alike) == (min(5, short[0]), 3)  # never longer
    assert sampler_schedule("fixed", 20, 25, alike) == full
    assert sampler_schedule("adaptive", 20, 25, np.zeros(5)) == full  # too few chains to weigh
    assert importance_share(split) == pytest.approx(0.25 / 0.4525)
    with pytest.raises(ValueError, match="schedule"):
        SamplingBelief(3, schedule="sometimes")


def _person_session(n: int) -> tuple[np.ndarray, list[tuple[int, int, str]]]:
    """Metres of 12 candidates over 4 features and ``n`` answers of a consistent person."""
    rng = np.random.default_rng(3)
    phi = rng.uniform(10.0, 80.0, (12, 4))
    cost = phi @ np.array([1.0, 1.5, 2.0, 2.5])
    answers = []
    for _ in range(n):
        i, j = (int(x) for x in rng.choice(12, 2, replace=False))
        rel = (cost[j] - cost[i]) / min(cost[i], cost[j])
        answers.append((i, j, "equal" if abs(rel) < 0.02 else ("a" if rel > 0 else "b")))
    return phi, answers


def _iterations(
    belief: SamplingBelief, phi: np.ndarray, answers: list, times: list | None = None
) -> tuple[int, SamplingBelief]:
    """The sampler iterations ``belief.update(phi, answers, times)`` runs (one pause each)."""
    calls: list[int] = []
    out = belief.update(phi, answers, times, pause=lambda: calls.append(1))
    return len(calls), out


def test_the_default_learner_runs_short_where_answers_agree_and_full_where_one_splits() -> None:
    from backend.learning.config import LearnerConfig

    phi, answers = _person_session(30)
    adaptive = LearnerConfig.default().belief(4, seed=1, n_samples=400)
    assert adaptive.schedule == "adaptive"
    fixed = SamplingBelief(4, seed=1, n_samples=400, relative=True, lapse=0.1)
    per_answer = fixed.burn_in + fixed.draws_per_chain * fixed.thin
    spent = []
    b = adaptive
    for n in range(1, len(answers) + 1):
        k, b = _iterations(b, phi, answers[:n])
        spent.append(k)
    assert spent[0] == per_answer  # the first answer moves the chains from the prior
    short = adaptive.draws_per_chain * belief_module.SHORT_THIN + belief_module.SHORT_BURN_IN
    assert set(spent) <= {per_answer, short}
    # A consistent person's later answers mostly move the belief little: at least 2x fewer.
    assert sum(spent) <= 0.5 * per_answer * len(answers)
    assert b.ess > 0.25 * b.n_samples and 0.1 < b.acceptance < 0.6
    # A question the chains disagree on: the candidates whose order the belief is least sure
    # of; its answer reweighs them much, and gets the full run.
    u = b.utilities(phi)
    sure = np.abs((u[:, :, None] > u[:, None, :]).mean(axis=0) - 0.5)
    i, j = np.unravel_index(np.argmin(sure + np.eye(12)), sure.shape)
    weights = b._answer_weights(b._state, phi @ b.basis, as_answers([(i, j, "a")], 12)[0], 31)
    assert importance_share(weights) < belief_module.MOVED_LITTLE
    assert _iterations(b, phi, [*answers, (int(i), int(j), "a")])[0] == per_answer


def test_an_adaptive_belief_is_a_function_of_answers_and_seed() -> None:
    from backend.learning.config import LearnerConfig

    phi, answers = _person_session(16)
    answers[6] = (answers[6][0], answers[6][1], "skip")
    times = [1.0 + 0.25 * k for k in range(len(answers))]

    def fresh() -> SamplingBelief:
        return LearnerConfig.default().belief(4, seed=3, n_samples=300)

    step = fresh()
    for n in range(len(answers) + 1):
        step = step.update(phi, answers[:n], times[:n])
    once = fresh().update(phi, answers, times)
    assert np.array_equal(step.samples, once.samples)
    assert np.array_equal(step.beta_samples, once.beta_samples)
    # An edit of an early answer replays the rest: as if it had been answered so from the start.
    edited = [*answers[:3], (answers[3][1], answers[3][0], answers[3][2]), *answers[4:]]
    assert np.array_equal(
        once.update(phi, edited, times).samples, fresh().update(phi, edited, times).samples
    )
    assert np.array_equal(
        once.update(phi, answers[:-2], times[:-2]).samples,
        fresh().update(phi, answers[:-2], times[:-2]).samples,
    )
    # Rebuilt in another process from its chain state, it continues as the replay does,
    # through short runs as well as full ones.
    given = fresh().update(phi, answers[:8], times[:8])
    rebuilt = fresh().from_chain(phi, answers[:8], given.chain_bytes(), times[:8])
    runs = []
    for n in range(9, len(answers) + 1):
        k, rebuilt = _iterations(rebuilt, phi, answers[:n], times[:n])
        runs.append(k)
    assert len(set(runs) - {0}) == 2  # both kinds of run were taken
    assert np.array_equal(rebuilt.samples, fresh().update(phi, answers, times).samples)


def _session_answers(k: int, n: int, seed: int, equal: bool) -> list[tuple[int, int, str]]:
    """``n`` answers on ``k`` candidates: strict ones, skips and (``equal``) "equal" ones."""
    rng = np.random.default_rng(100 + seed)
    choices = ["a", "b", "a", "b", "skip"] + (["equal", "equal"] if equal else [])
    out = []
    for _ in range(n):
        i, j = (int(v) for v in rng.choice(k, 2, replace=False))
        out.append((i, j, str(rng.choice(choices))))
    return out


def _chain_arrays(b: SamplingBelief) -> list[object]:
    s = b._state
    return [b.samples, b.beta_samples, b.delta_samples, s.z, s.log_beta, s.log_delta,
            s.draws_log_beta, s.draws_log_delta, s.sigma, s.sigma_beta, s.ess, s.acceptance]  # fmt: skip


SESSION_VARIANTS = {
    "traversability": ({}, None),
    "concealment": ({}, "concealment"),
    "beta fixed": ({"infer_beta": False}, None),
    "no equal": ({"equal_margin": 0.0, "infer_margin": False}, None),
    "margin fixed": ({"infer_margin": False}, "concealment"),
}


@pytest.mark.parametrize("variant", sorted(SESSION_VARIANTS))
@pytest.mark.parametrize(
    ("k", "g", "n", "seed", "ratio_prior"),
    [(2, 3, 3, 0, True), (30, 12, 16, 1, True), (15, 8, 9, 2, False), (9, 5, 12, 3, True)],
)
def test_the_compiled_sampler_gives_the_numpy_chains_to_the_bit(
    variant: str, k: int, g: int, n: int, seed: int, ratio_prior: bool,
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    """A session's beliefs (the default learner and its variants), updated answer by answer and
    at once, with skips, "equal" answers and an edit, are the numpy path's chains exactly."""
    from dataclasses import replace

    from backend.learning import LearnerConfig, kernels
    from backend.learning import belief as belief_module

    if not kernels.COMPILED_SAMPLER:
        pytest.skip("numpy's exp, log or sums here are not the compiled loops': numpy runs")
    user, mode = SESSION_VARIANTS[variant]
    base = LearnerConfig.default()
    config = replace(base, user_model=replace(base.user_model, **user), ratio_prior=ratio_prior)
    rng = np.random.default_rng(seed)
    phi = rng.uniform(20.0, 400.0, size=(k, g))
    answers = _session_answers(k, n, seed, config.user_model.equal_margin > 0)
    edited = [*answers[:-2], (answers[-2][1], answers[-2][0], "a")]
    targets: dict[str, list[np.ndarray]] = {"_compiled_target": [], "_numpy_target": []}

    def recorded(name: str) -> object:
        make = getattr(SamplingBelief, name)

        def made(self: SamplingBelief, *args: object) -> object:
            target = make(self, *args)

            def run(pts: np.ndarray) -> np.ndarray:
                out = target(pts)
                targets[name].append(out.copy())
                return out

            return run

        return made

    def session() -> list[SamplingBelief]:
        b = config.belief(g, seed=seed, n_samples=200, mode=mode)
        out = [b.update(phi, [])]
        for m in (1, 2, n // 2, n):
            b = b.update(phi, answers[:m])
            out.append(b)
        out.append(b.update(phi, edited))
        out.append(config.belief(g, seed=seed, n_samples=200, mode=mode).update(phi, answers))
        return out

    for name in targets:
        monkeypatch.setattr(SamplingBelief, name, recorded(name))
    compiled = session()
    monkeypatch.setattr(belief_module, "COMPILED_ROWS", False)
    monkeypatch.setattr(belief_module, "COMPILED_SAMPLER", False)
    plain = session()
    # Every log target the chains saw, and the chains themselves.
    fast, slow = targets["_compiled_target"], targets["_numpy_target"]
    assert len(fast) == len(slow) > 0
    assert all(np.array_equal(a, b) for a, b in zip(fast, slow, strict=True))
    for a, b in zip(compiled, plain, strict=True):
        for x, y in zip(_chain_arrays(a), _chain_arrays(b), strict=True):
            assert (x is None and y is None) or np.array_equal(x, y)  # type: ignore[arg-type]


@pytest.mark.parametrize("g", [3, 7, 8, 9, 12, 16])
@pytest.mark.parametrize("ratio_prior", [True, False])
def test_the_compiled_target_is_the_numpy_target_to_the_bit(
    g: int, ratio_prior: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The sampler's log target at spread-out points (costs far apart, margins and
    rationalities over their priors' range), compiled and numpy, for 8 or more features too
    (numpy's sums in blocks of eight)."""
    from backend.learning import LearnerConfig, kernels
    from backend.learning import belief as belief_module

    if not kernels.COMPILED_SAMPLER:
        pytest.skip("numpy's exp, log or sums here are not the compiled loops': numpy runs")
    config = LearnerConfig.default()
    if not ratio_prior:
        config = LearnerConfig(ratio_prior=False)
    b = config.belief(g, seed=4, n_samples=400, mode="concealment")
    rng = np.random.default_rng(g)
    phi = rng.uniform(5.0, 900.0, size=(11, g))
    b = b.update(phi, [])
    answers = _session_answers(11, 40, g, equal=True)
    ev = b.evidence(phi @ b.basis, [Answer(*a) for a in answers])
    c = b.n_chains
    pts = np.hstack([3.0 * rng.standard_normal((c, g)), rng.normal(3.0, 1.5, (c, 1)),
                     rng.normal(-4.0, 1.5, (c, 1))])  # fmt: skip
    pts[:9, 0], pts[9:18, -3] = 60.0, -70.0  # beyond the costs' clip
    fixed = np.full(c, 3.0)
    compiled = b._compiled_target(ev, g, g + 2, fixed, True)(pts)
    monkeypatch.setattr(belief_module, "COMPILED_ROWS", False)
    prior, direction = b.radial(pts[:, :g])
    fast_direction, fast_prior = np.empty((c, g)), np.empty(c)
    kernels.relative_points(pts, g, pts[:, :g] @ b._prior_precision,
                            b.max_ratio or 0.0, fast_direction, fast_prior)  # fmt: skip
    assert np.array_equal(fast_prior, prior) and np.array_equal(fast_direction, direction)
    x, y = b.margins(direction, ev)
    plain = prior + b._loglik_margins(x, y, pts[:, g], pts[:, -1])
    assert np.isfinite(compiled).all() and np.array_equal(compiled, plain)


def test_numpys_sums_are_in_the_compiled_loops_order() -> None:
    """The compiled sampler runs only where numpy adds as its loops do (else numpy's path):
    here it does, for rows shorter and longer than numpy's blocks of eight."""
    from backend.learning import kernels

    assert kernels.same_sums()
    rng = np.random.default_rng(5)
    for r in range(1, 41):
        x = rng.standard_normal((50, r)) * np.exp(rng.uniform(-15.0, 15.0, (50, r)))
        compiled = [0.0 + kernels._pairwise_sum(row, r) for row in x]
        assert np.array_equal(x.sum(axis=1), compiled)


def test_the_compiled_accept_step_is_numpys_at_the_ties() -> None:
    """Chains whose ``log(u)`` is the log ratio to within a rounding move exactly as numpy's
    ``log(u) < ll_prop - ll`` says, rows and log targets copied whole."""
    from backend.learning import kernels

    if not kernels.COMPILED_ROWS:
        pytest.skip("numpy's log here is not the C library's: the numpy path runs")
    rng = np.random.default_rng(6)
    c = 4000
    ll, ll_prop = rng.normal(-50.0, 5.0, c), rng.normal(-50.0, 5.0, c)
    gap = ll_prop - ll
    u = np.where(gap < 0, np.exp(np.minimum(gap, 0.0)), rng.random(c))  # log(u) ~ gap
    u[::2] = np.nextafter(u[::2], 0.0)
    v, prop = rng.standard_normal((c, 9)), rng.standard_normal((c, 9))
    accept = np.log(u) < ll_prop - ll
    assert 0 < accept.sum() < c and (~accept & (gap < 0)).any()
    want_v, want_ll = v.copy(), ll.copy()
    want_v[accept] = prop[accept]
    want_ll[accept] = ll_prop[accept]
    assert kernels.accept_rows(u, ll_prop, ll, prop, v) == int(accept.sum())
    assert np.array_equal(v, want_v) and np.array_equal(ll, want_ll)


def test_the_warm_up_loads_the_loops_a_session_step_runs() -> None:
    """A belief worker warms the compiled loops up before its first step: the step then
    finds each of them compiled for the very argument types it passes (no compiling)."""
    from backend.learning import LearnerConfig, kernels

    if not kernels.COMPILED_SAMPLER:
        pytest.skip("numpy's exp, log or sums here are not the compiled loops': numpy runs")
    loops = [kernels.strict_rows, kernels.relative_points, kernels.relative_target,
             kernels.accept_rows]  # fmt: skip
    kernels.warm_up()
    warmed = [list(f.signatures) for f in loops]
    phi = np.random.default_rng(2).uniform(20.0, 400.0, size=(6, 5))
    for mode in (None, "concealment"):
        b = LearnerConfig.default().belief(5, seed=1, n_samples=40, mode=mode)
        b.update(phi, [(0, 1, "a"), (2, 3, "equal"), (4, 5, "skip"), (1, 4, "b")])
    assert [list(f.signatures) for f in loops] == warmed
