"""The pooled model of a study: whom it trusts, how little a random annotator moves it, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from backend.learning import kernels
from backend.learning.config import LearnerConfig
from backend.learning.pooled import (
    PRIOR_CAREFUL,
    AnnotatorAnswers,
    PooledModel,
    fit_naive,
    fit_pooled,
    pooled_curve,
)

K, D = 12, 4
TRUE = -np.array([1.0, 1.6, 2.2, 3.0])
"""Minus costs per metre of four features (metres features: the relative model)."""


def _phi() -> np.ndarray:
    return np.random.default_rng(5).uniform(10.0, 80.0, (K, D))


def _annotator(name: str, seed: int, *, careless: bool = False, n: int = 25) -> AnnotatorAnswers:
    """A person judging the paths' costs (relative difference, k = 30, lapse 0.05, 2 % "equal"),
    or one clicking A or B at random."""
    phi = _phi()
    cost = -(phi @ TRUE)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        i, j = (int(v) for v in rng.choice(K, 2, replace=False))
        rel = (cost[j] - cost[i]) / min(cost[i], cost[j])
        if careless or rng.random() < 0.05:
            choice = int(rng.integers(2))
        elif abs(rel) < 0.02:
            choice = 2
        else:
            choice = 0 if rng.random() < 1.0 / (1.0 + np.exp(-30.0 * rel)) else 1
        out.append((i, j, choice))
    return AnnotatorAnswers.of(name, out)


def _cos(a: np.ndarray, b: np.ndarray) -> float:
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


@pytest.fixture(scope="module")
def study() -> dict[str, PooledModel]:
    careful = [_annotator(f"careful{n}", n) for n in range(3)]
    careless = [_annotator(f"random{n}", 50 + n, careless=True) for n in range(2)]
    cfg, phi = LearnerConfig.default(), _phi()
    return {
        "pooled": fit_pooled(phi, careful + careless, cfg, individual=False),
        "pooled_careful": fit_pooled(phi, careful, cfg, individual=False),
        "naive": fit_naive(phi, careful + careless, cfg, individual=False),
        "naive_careful": fit_naive(phi, careful, cfg, individual=False),
    }


def test_random_annotators_get_low_reliability(study: dict[str, PooledModel]) -> None:
    rel = study["pooled"].reliability
    assert min(rel["careful0"], rel["careful1"], rel["careful2"]) > 0.9
    assert max(rel["random0"], rel["random1"]) < 0.2
    lapse = study["pooled"].lapse
    assert max(lapse["careful0"], lapse["careful1"], lapse["careful2"]) < 0.2
    assert min(lapse["random0"], lapse["random1"]) > 0.8
    for r in rel.values():
        assert 0.0 <= r <= 1.0


def test_random_annotators_hardly_move_the_pooled_weights(study: dict[str, PooledModel]) -> None:
    pooled_drag = 1.0 - _cos(study["pooled"].mean, study["pooled_careful"].mean)
    naive_drag = 1.0 - _cos(study["naive"].mean, study["naive_careful"].mean)
    assert pooled_drag < 2e-3
    assert pooled_drag < naive_drag / 3.0
    # Both pools of the careful alone are one and the same model (every annotator trusted).
    assert _cos(study["pooled_careful"].mean, study["naive_careful"].mean) > 0.999


def test_the_model_reports_what_it_pooled(study: dict[str, PooledModel]) -> None:
    m = study["pooled"]
    assert m.n_answers == 5 * 25 and m.n_annotators == 5
    assert m.mean.shape == m.std.shape == m.weights.shape == (D,)
    assert np.linalg.norm(m.mean) == pytest.approx(1.0)
    assert (m.weights < 0).all()  # metres weights: every metre costs
    assert m.uninformed_groups == ()
    assert set(m.rationality) == set(m.reliability) == set(m.lapse)
    assert study["naive"].reliability == dict.fromkeys(m.reliability, 1.0)


def test_a_careful_annotator_alone_gives_about_their_own_belief() -> None:
    cfg, phi = LearnerConfig.default(), _phi()
    ann = _annotator("careful0", 0)
    belief = cfg.belief(D, seed=0).update(phi, ann.answers())
    m = fit_pooled(phi, [ann], cfg)
    assert _cos(m.mean, belief.mean) > 0.999
    assert _cos(m.individual["careful0"], belief.mean) > 0.995  # fewer chains: a display value
    assert m.reliability["careful0"] > 0.95


def test_the_fit_is_deterministic_from_answers_and_seed() -> None:
    cfg, phi = LearnerConfig.thesis(), _phi() / _phi().sum(axis=1, keepdims=True)
    anns = [_annotator("a", 1, n=10), _annotator("b", 2, careless=True, n=10)]
    one = fit_pooled(phi, anns, cfg, seed=3, individual=False)
    two = fit_pooled(phi, anns, cfg, seed=3, individual=False)
    assert np.array_equal(one.samples, two.samples) and one.reliability == two.reliability
    other = fit_pooled(phi, anns, cfg, seed=4, individual=False)
    assert not np.array_equal(one.samples, other.samples)


def test_the_curve_ends_with_the_pooled_model() -> None:
    cfg, phi = LearnerConfig.default(), _phi()
    a, b = _annotator("a", 1, n=6), _annotator("b", 2, n=5)
    timeline = [("a", *a.pairs[k], a.choices[k]) for k in range(6)]
    timeline[3:3] = [("b", *b.pairs[k], b.choices[k]) for k in range(5)]
    curve = pooled_curve(phi, timeline, cfg, seed=1, every=4)
    assert [m.n_answers for m in curve] == [4, 8, 11]
    last = fit_pooled(phi, [a, b], cfg, seed=1, individual=False)
    assert np.array_equal(curve[-1].samples, last.samples)
    with pytest.raises(ValueError, match="every"):
        pooled_curve(phi, timeline, cfg, every=0)


def test_bad_answers_are_refused_with_a_sentence() -> None:
    cfg, phi = LearnerConfig.default(), _phi()
    with pytest.raises(ValueError, match="outside the study"):
        fit_pooled(phi, [AnnotatorAnswers.of("x", [(0, K, "a")])], cfg)
    with pytest.raises(ValueError, match="name of their own"):
        fit_pooled(phi, [_annotator("x", 1, n=2), _annotator("x", 2, n=2)], cfg)
    with pytest.raises(ValueError, match="choice"):
        AnnotatorAnswers("x", np.array([[0, 1]]), np.array([3]))


def test_annotators_without_answers_keep_the_prior() -> None:
    cfg, phi = LearnerConfig.default(), _phi()
    empty = AnnotatorAnswers.of("empty", [])
    m = fit_pooled(phi, [empty, _annotator("a", 1, n=4)], cfg)
    assert m.reliability["empty"] == pytest.approx(PRIOR_CAREFUL)
    assert m.n_annotators == 1 and m.n_answers == 4 and set(m.individual) == {"empty", "a"}
    none = fit_pooled(phi, [], cfg)
    assert none.n_answers == 0 and none.reliability == {} and none.individual == {}
    assert pooled_curve(phi, [], cfg) == []


def test_with_few_answers_random_clickers_are_trusted_less_than_careful_ones() -> None:
    cfg, phi = LearnerConfig.default(), _phi()
    for run, n in enumerate((12, 14, 16, 20)):
        careful = [_annotator(f"careful{k}", 10 * run + k, n=n) for k in range(4)]
        careless = [
            _annotator(f"random{k}", 500 + 10 * run + k, careless=True, n=n) for k in range(2)
        ]
        rel = fit_pooled(phi, careful + careless, cfg, seed=run, individual=False).reliability
        assert max(rel[a.name] for a in careless) < min(rel[a.name] for a in careful), (n, rel)


@pytest.mark.parametrize("config", [LearnerConfig.default(), LearnerConfig.thesis()])
def test_a_careful_annotators_likelihood_is_the_session_learners(config: LearnerConfig) -> None:
    """What the pool makes of a careful annotator's answers is what their own session's
    learner makes of them: answer by answer, the belief's likelihood, with no prior added."""
    from backend.learning.pooled import _Posterior  # the pool's likelihood, not public

    phi = _phi() if config.relative else _phi() / _phi().sum(axis=1, keepdims=True)
    anns = [_annotator("a", 1, n=9), _annotator("b", 2, n=7)]
    post = _Posterior(phi, anns, config, seed=0, mode=None, infer_beta=True)
    points = post.prior_points(np.random.default_rng(1), 5)
    _, direction = post.radial(points)
    x, y = post.margins(direction)
    log_beta = np.log([[15.0, 30.0]] * 5)
    log_delta = np.log([[0.02, 0.03]] * 5) if post.infer_delta else None
    got = post.per_annotator(x, y, log_beta, log_delta)
    b = post.belief
    for k, ann in enumerate(anns):
        ev = b.evidence(phi @ b.basis, ann.answers())
        xs, ys = b.margins(np.ascontiguousarray(direction[:, 0]), ev)
        ld = None if log_delta is None else log_delta[:, k]
        want = b.answer_loglik(xs, ys, log_beta[:, k], ld)
        np.testing.assert_allclose(got[:, k], want, rtol=1e-9, atol=1e-9)


def test_the_compiled_rows_are_the_beliefs_numbers_to_the_bit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The pool's compiled likelihood of each answer is the belief's numpy one exactly, not
    nearly: stored fits and their figures are the same either way. The margins run from
    close calls to far past the clip, so that skipped exponentials are exercised."""
    from backend.learning import pooled

    if not pooled._COMPILED_ROWS:
        pytest.skip("numpy's exp and log are not the C library's here: the numpy path runs")
    rng = np.random.default_rng(3)
    b = LearnerConfig.default().belief(D, seed=0, n_samples=1)
    n, c, j_n = 60, 33, 3
    x = rng.standard_normal((n, c)) * rng.choice([1e-3, 0.05, 1.0, 40.0], (n, 1))
    owner = np.sort(rng.integers(0, j_n, n)).astype(np.intp)
    log_beta = np.log(20.0) + 1.5 * rng.standard_normal((c, j_n))
    log_delta = np.log(0.02) + rng.standard_normal((c, j_n))
    beta, m, sharp = b.relative_scales(log_beta.T.copy(), log_delta.T.copy())
    scales = np.empty((3, j_n, c))
    pooled._scales(log_beta, log_delta, True, b.user.delta, b.user.weak, *scales)
    for got, want in zip(scales, (beta, m, sharp), strict=True):
        assert np.array_equal(got, want)
    e = sharp[owner] * (m[owner] - np.abs(x))
    assert 0.1 < np.mean(e < kernels.EXACT_ONE) < 0.9
    got = np.empty((n, c))
    pooled._strict_rows(x, owner, beta, m, sharp, b.lapse, b.user.weak, got)
    assert np.array_equal(got, b.strict_log_p(x, beta[owner], m[owner], sharp[owner]))
    kernels.equal_rows(x, owner, m, sharp, b.equal_lapse_log, got)
    want = b.equal_log_p(x, m[owner], sharp[owner]) + b.equal_lapse_log
    assert np.array_equal(got, want)

    # And the whole of a pool's likelihood, margins included, compiled or not.
    phi = _phi()
    anns = [_annotator("a", 1, n=20), _annotator("b", 2, n=15), _annotator("c", 3, n=12)]
    post = pooled._Posterior(phi, anns, LearnerConfig.default(), seed=0, mode=None, infer_beta=True)
    points = post.prior_points(np.random.default_rng(1), c)
    _, direction = post.radial(points)
    x, y = (v.copy() for v in post.margins(direction))
    got = post.per_annotator(x, y, log_beta, log_delta)
    xs, ys = post.belief.margins(np.ascontiguousarray(direction[:, 0]), post.evidence[0])
    assert np.array_equal(x, xs) and np.array_equal(y, ys)
    monkeypatch.setattr(pooled, "_COMPILED_ROWS", False)
    assert np.array_equal(got, post.per_annotator(x, y, log_beta, log_delta))
