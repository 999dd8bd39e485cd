"""A belief's chain state as bytes: rebuilt elsewhere, it equals the replay bit for bit."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from backend.learning import SamplingBelief

ANSWERS = [(0, 1, "a"), (2, 3, "b"), (4, 5, "skip"), (6, 7, "equal"), (1, 8, "a"), (3, 2, "skip")]
TIMES = [2.5, 4.0, None, 3.0, 1.5, None]
CONFIGS: dict[str, dict[str, Any]] = {
    "thesis": {},
    "inferred rationality and lapses": {"infer_beta": True, "lapse": 0.05, "n_samples": 300},
    "relative, margin and times": {
        "relative": True,
        "infer_delta": True,
        "response_time": True,
        "delta": 0.05,
        "max_ratio": 20.0,
        "n_samples": 300,
    },
    "relative, adaptive schedule": {
        "relative": True,
        "infer_beta": True,
        "lapse": 0.1,
        "infer_delta": True,
        "response_time": True,
        "delta": 0.05,
        "schedule": "adaptive",
        "n_samples": 300,
    },
}


def _features(relative: bool) -> np.ndarray:
    rng = np.random.default_rng(7)
    phi = rng.random((10, 4))
    # Relative model: metres per group (positive); thesis model: shares that sum to one.
    return phi * 50.0 if relative else phi / phi.sum(axis=1, keepdims=True)


def _same(a: SamplingBelief, b: SamplingBelief) -> bool:
    sa, sb = a._state, b._state
    for name in ("z", "log_beta", "draws", "draws_log_beta", "log_delta", "draws_log_delta"):
        x, y = getattr(sa, name), getattr(sb, name)
        if (x is None) != (y is None) or (x is not None and x.tobytes() != y.tobytes()):
            return False
    scalars = ("sigma", "sigma_beta", "ess", "acceptance")
    return all(getattr(sa, k) == getattr(sb, k) for k in scalars) and a.answers == b.answers


@pytest.mark.parametrize("config", list(CONFIGS), ids=list(CONFIGS))
def test_rebuilt_from_its_chain_state_a_belief_equals_the_replay(config: str) -> None:
    options = CONFIGS[config]
    prior = SamplingBelief(4, seed=5, **options)
    phi = _features(options.get("relative", False))
    times = TIMES if options.get("response_time") else None

    def replay(n: int) -> SamplingBelief:
        return prior.update(phi, ANSWERS[:n], None if times is None else times[:n])

    for n in (1, 3, 4):  # after an answer, after a skip, after "equal"
        given = replay(n)
        data = given.chain_bytes()
        rebuilt = SamplingBelief(4, seed=5, **options).from_chain(
            phi, ANSWERS[:n], data, None if times is None else times[:n]
        )
        assert _same(rebuilt, given)
        assert rebuilt.summary(list("abcd")) == given.summary(list("abcd"))
        assert rebuilt.chain_bytes() == data
        for m in (n + 1, len(ANSWERS), n - 1, 0):  # continued, to the end, undone, all undone
            sub = None if times is None else times[:m]
            assert _same(rebuilt.update(phi, ANSWERS[:m], sub), replay(m)), (n, m)


def test_a_chain_state_of_other_answers_or_settings_is_refused() -> None:
    phi = _features(False)
    data = SamplingBelief(4, seed=5).update(phi, ANSWERS[:2]).chain_bytes()
    for belief, answers, features in [
        (SamplingBelief(4, seed=5), ANSWERS[:1], phi),  # fewer answers
        (SamplingBelief(4, seed=5), [(0, 1, "b"), ANSWERS[1]], phi),  # another choice
        (SamplingBelief(4, seed=6), ANSWERS[:2], phi),  # another seed
        (SamplingBelief(4, seed=5, beta=3.0), ANSWERS[:2], phi),  # another model
        (SamplingBelief(4, seed=5), ANSWERS[:2], phi[::-1]),  # other candidates
    ]:
        with pytest.raises(ValueError, match="follows other answers"):
            belief.from_chain(features, answers, data)
    with pytest.raises(ValueError, match="not a belief's chain state"):
        SamplingBelief(4, seed=5).from_chain(phi, ANSWERS[:2], b"not npz")
    with pytest.raises(ValueError, match="no chains worth sharing"):
        SamplingBelief(4, seed=5).chain_bytes()
