"""The belief over the expert's reward weights: posterior samples by Metropolis-Hastings.

APReL's ``SamplingBasedBelief`` (Biyik et al., "APReL: A Library for Active
Preference-based Reward Learning Algorithms", HRI 2022) runs one Metropolis-
Hastings chain in Python; here many chains run side by side, vectorised in
numpy, so a belief update takes milliseconds and yields hundreds of effective
samples.

The posterior is over unit-norm weights ``w`` (a reward's scale is absorbed by
the rationality ``beta``) with a prior uniform on the sphere, and the
likelihood of :class:`~backend.learning.user_model.SoftmaxUser`.

Identifiability
    Only reward *differences* between candidates enter the likelihood, so a
    direction ``v`` with ``v . (phi_i - phi_j) = 0`` for every pair of candidates
    can never be learned. With ``identifiable=True`` (the default) the chains live
    on the unit sphere of the span of the candidates' feature differences. For
    traversability, one-hot-mean features sum to one, so that span is orthogonal
    to the all-ones direction: the weights are *centred* (they sum to zero, and
    adding a constant to every weight changes no preference). A group absent
    from every candidate (or present in the same share everywhere) is reported
    in :attr:`SamplingBelief.uninformed_groups` and gets weight 0.

Robust model (for path-integral features; Ghosal et al., "The Effect of
Modeling Human Rationality Level on Learning Rewards from Multiple Feedback
Types", AAAI 2023, on inferring rationality; the lapse mixture of psychophysics)
    With ``relative=True`` the weights are minus costs per metre of metres
    features (:mod:`backend.planning.features`): a path's cost is
    ``C = -w . m > 0``, every informed weight is negative (the prior lives on
    the negative orthant of the sphere: every metre costs something), and the
    answer follows the *relative* cost difference, ``u = beta * log(C_B / C_A)``:
    a person tells 100 m from 102 m as easily as 1 km from 1.02 km. The
    length (all ones) is then a direction like any other, so the weights are
    not centred; the chains live on the coordinates of the informed features.
    ``lapse`` mixes in a random click: ``P(a) = lapse / 2 + (1 - lapse) P_model(a)``
    (an "equal" answer is never a slip). "About equal" is a just-noticeable
    difference, as B-Pref's simulated teachers and the labelling page have it:
    ``delta`` is then the *relative* margin (0.02: paths within 2 % of each
    other look the same), below which "equal" is likely and above which the
    choice is logistic in ``beta x`` (:meth:`SamplingBelief._loglik_relative`);
    the margin explains the "equal" answers and the rationality the others.
    ``infer_beta`` and ``infer_delta`` sample the rationality and the margin per
    session, with log-normal priors around ``beta`` and ``delta``.

Sampler
    ``n_chains = ceil(n_samples / draws_per_chain)`` independent chains. Each
    chain moves a point ``v`` of R^r (r = the identifiable subspace's dimension)
    whose density is the likelihood of the direction ``v / |v|`` times a radial
    density concentrated around ``|v| = 1``; any radial density leaves the
    direction uniform a priori, so the directions are exact posterior samples
    on the sphere. In R^r a Gaussian random walk is symmetric however it is
    shaped, so the proposal ``v + sigma * L xi`` uses ``L L^T`` = the covariance
    of all chains' points at the start of the update (shrunk a little towards
    isotropy): the walk steps far along the posterior's long axes and little
    along its short ones, as adaptive Metropolis does (Haario et al. 2001),
    with the ensemble rather than the past supplying the covariance.
    After each answer the chains continue from where they stopped (warm start),
    run ``burn_in`` iterations in which ``sigma`` adapts towards an acceptance
    rate of 0.3, then record ``draws_per_chain`` states ``thin`` iterations apart
    with ``sigma`` fixed (a valid Markov chain). The defaults (500 chains for
    1,000 samples, 20 burn-in iterations, 2 draws 25 iterations apart) give an
    effective sample size near 700 of 1,000 after 100 answers on the demo
    world's candidates: one new answer moves the posterior little, so a short
    burn-in from the previous posterior suffices, while a random walk at 30 %
    acceptance in 5-7 dimensions needs tens of iterations to forget where it
    was -- hence many chains with few, widely thinned draws each rather than
    few long chains.

    With ``schedule="adaptive"`` (the learner of metres features) an answer runs
    the full schedule only when it moved the posterior: the chains' points follow
    the posterior before the answer, and the answer's likelihood at each of them is
    the importance weight that makes them draws of the posterior after it. When
    those weights leave at least 90 % of the chains effective (Kish's effective
    sample size), the chains already stand almost where the new posterior puts
    them, and a short run (no burn-in, 2 draws 5 iterations apart: 10 instead
    of 70 iterations) moves them the little way left; the first answer (chains
    from the prior) and an answer that reweighs the chains much (a question the
    chains disagree on, a surprising answer, an edit replayed) get the full run
    (:func:`sampler_schedule`). Every answer's chains continue the ones before, so
    a session's chains still run hundreds of iterations in all. Measured on
    person-like sessions of 30 answers (``benchmarks/RESULTS.md``): about three
    answers in four take the short run, some 825 iterations per session against
    2,100, and the samples' means, spreads and 90 % quantiles stand as close to a
    long run's as the fixed schedule's; the reported effective sample size
    (from the two draws' correlation) is lower, about 370 of 1,000 against 500.

Determinism
    The chains' random numbers after ``n`` answers come from a generator seeded
    with ``(seed, n)``; the state after ``n`` answers is always computed from the
    state after ``n - 1`` answers (a skip leaves it as it was), and so is the
    length of its run (the adaptive schedule reads only that state and the
    answer). An update runs only
    the steps after the longest prefix its answers share with the current
    belief's (the chains after each answer are kept, so undo costs one step);
    new features replay every step from the prior. So the weights are a function of
    (features, answers, seed) alone: a rebuild after a restart gives bit-identical
    samples, whether done in one call or answer by answer.
"""

from __future__ import annotations

import hashlib
import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.learning.kernels import (
    COMPILED_ROWS,
    COMPILED_SAMPLER,
    accept_rows,
    relative_points,
    relative_target,
    strict_rows,
)
from backend.learning.query import Answer, as_answers
from backend.learning.user_model import DEFAULT_BETA, DEFAULT_DELTA, SoftmaxUser, log_sigmoid

TARGET_ACCEPTANCE = 0.3
_ADAPT_EVERY = 10
_SIGMA_RANGE = (1e-3, 5.0)
_RADIAL_SD = 0.1
"""Spread of the chains' radius around 1 (any radial density leaves directions uniform)."""
_SHRINKAGE = 0.1
"""Weight of the isotropic part of the proposal covariance (robust with few chains)."""
LOG_BETA_PRIOR_SD = 1.0
"""Spread (in log units) of the log-normal prior on beta when beta is inferred."""
_MIN_COST = 1e-12
"""Floor of a path's cost under a sample (relative model): costs are positive on the orthant."""
DDM_BOUNDARY = 1.5
"""Response-time evidence: the drift-diffusion bound separation assumed for a person."""
DDM_NON_DECISION_S = 0.5
"""Response-time evidence: seconds of looking and clicking assumed outside the decision."""
DDM_TIME_SD = 0.5
"""Response-time evidence: spread of a decision time around its expectation, in log units."""
_COST_PRIOR_SD = 1.5
"""Relative model: prior spread of each cost's log-odds: costs spread over the whole allowed range."""
_EQUAL_SHARPNESS = 4.0
"""Relative model: "equal" becomes unlikely over about a margin's width (slope 4 / margin)."""
LOG_DELTA_PRIOR_SD = 0.7
"""Spread (in log units) of the log-normal prior on the "about equal" margin when inferred."""
SCHEDULES = ("fixed", "adaptive")
"""How many sampler iterations an answer gets (see :func:`sampler_schedule`)."""
MOVED_LITTLE = 0.9
"""Adaptive schedule: a new answer moved the posterior little when the importance weights it
gives the chains' points keep at least this share of them effective (see :func:`sampler_schedule`)."""
SHORT_BURN_IN = 0
"""Adaptive schedule: burn-in iterations of a short run (sigma keeps the last run's value)."""
SHORT_THIN = 5
"""Adaptive schedule: iterations between the draws of a short run."""
_MIN_WEIGHED_CHAINS = 20
"""Adaptive schedule: fewer chains than this say too little of how far the posterior moved."""
SAMPLER_VERSION = 2
"""Which arithmetic the sampler does (2: the relative prior's quadratic form as a product and
a sum); in a chain state's digest, so that a state another version made, whose continuation
would differ in the last bits from a replay here, is replayed over instead."""


@dataclass(frozen=True)
class _ChainState:
    """Where the chains are after some number of answers."""

    z: NDArray[np.float64]
    """(C, r) chain points in the identifiable subspace's coordinates (directions = weights)."""
    log_beta: NDArray[np.float64]
    """(C,) log rationality of each chain (constant when beta is fixed)."""
    sigma: float
    sigma_beta: float
    draws: NDArray[np.float64] | None
    """(S, C, r) recorded states: the posterior samples (None in the history)."""
    draws_log_beta: NDArray[np.float64] | None
    """(S, C) their log beta."""
    ess: float
    acceptance: float
    log_delta: NDArray[np.float64] | None = None
    """(C,) log margin of each chain (None when the margin is fixed)."""
    draws_log_delta: NDArray[np.float64] | None = None
    """(S, C) their log margin."""


def _light(state: _ChainState) -> _ChainState:
    """The state without its samples: enough to continue the chains from."""
    return replace(state, draws=None, draws_log_beta=None, draws_log_delta=None)


@dataclass(frozen=True)
class Evidence:
    """The answers as difference vectors, in subspace coordinates."""

    strict: NDArray[np.float64]
    """(n_strict, r) phi_winner - phi_loser for every "a"/"b" answer."""
    equal: NDArray[np.float64]
    """(n_equal, r) phi_i - phi_j for every "equal" answer."""
    rows: NDArray[np.float64] | None = None
    """Relative model: (K', r) the features of the candidates the answers name."""
    win: NDArray[np.intp] | None = None
    """Relative model: (n_strict,) row of each strict answer's preferred candidate ..."""
    lose: NDArray[np.intp] | None = None
    """... and of the other one."""
    eq_i: NDArray[np.intp] | None = None
    """Relative model: (n_equal,) rows of the two candidates of each "equal" answer."""
    eq_j: NDArray[np.intp] | None = None
    seconds: NDArray[np.float64] | None = None
    """Relative model: (n_strict,) each strict answer's response time (NaN: unknown)."""


def _as_times(times: Sequence[float | None] | None, n: int) -> list[float | None]:
    """Validated response times, one per answer (None where unknown)."""
    if times is None:
        return [None] * n
    if len(times) != n:
        raise ValueError(f"{len(times)} response times given for {n} answers.")
    out: list[float | None] = []
    for k, t in enumerate(times):
        if t is None:
            out.append(None)
            continue
        value = float(t)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"Response time {k} must be a positive number of seconds; got {t!r}.")
        out.append(value)
    return out


def uniform_on_sphere(
    rng: np.random.Generator, shape: tuple[int, ...], dim: int
) -> NDArray[np.float64]:
    """``shape + (dim,)`` points uniform on the unit sphere of R^dim."""
    x = rng.standard_normal((*shape, dim))
    norm = np.linalg.norm(x, axis=-1, keepdims=True)
    # A zero draw has probability 0; guard anyway so that no NaN can appear.
    return x / np.where(norm > 0, norm, 1.0)


def _proposal_shape(z: NDArray[np.float64]) -> NDArray[np.float64]:
    """(r, r) Cholesky factor of the chains' covariance, shrunk towards isotropy."""
    c, r = z.shape
    if c <= r:
        # Too few chains to estimate a shape: the spread of uniform points on the sphere.
        return np.eye(r) / math.sqrt(r)
    cov = np.cov(z.T).reshape(r, r)
    iso = max(float(np.trace(cov)) / r, 1e-12)
    cov = (1.0 - _SHRINKAGE) * cov + _SHRINKAGE * iso * np.eye(r)
    return np.linalg.cholesky(cov + 1e-12 * np.eye(r))


def effective_sample_size(draws: NDArray[np.float64]) -> float:
    """Multi-chain effective sample size, the smallest over coordinates.

    Gelman et al., Bayesian Data Analysis (3rd ed.), section 11.5: the
    autocorrelation at lag t from the variogram across chains, summed by
    Geyer's initial positive sequence, with the between-chain variance in the
    variance estimate (so chains that have not mixed lower the figure).

    Parameters
    ----------
    draws
        (S, C, d) ``S`` draws of each of ``C`` chains.

    Returns
    -------
    The effective number of independent draws, at most ``S * C``.
    """
    s, c, d = draws.shape
    n = s * c
    if s < 2 or c < 2:
        return float(n)
    chain_mean = draws.mean(axis=0)
    within = draws.var(axis=0, ddof=1).mean(axis=0)
    between = s * chain_mean.var(axis=0, ddof=1)
    var_plus = (s - 1) / s * within + between / s
    rho = np.ones((s, d))
    for t in range(1, s):
        vario = ((draws[t:] - draws[:-t]) ** 2).mean(axis=(0, 1))
        rho[t] = 1.0 - vario / (2.0 * np.where(var_plus > 0, var_plus, 1.0))
    best = float(n)
    for k in range(d):
        if var_plus[k] <= 1e-300:
            continue  # a coordinate that never moves (e.g. a 1-D sphere's sign) is not a rate
        tau = -1.0
        for t in range(0, s - 1, 2):
            pair = rho[t, k] + rho[t + 1, k]
            if pair < 0:
                break
            tau += 2.0 * pair
        best = min(best, n / max(tau, 1.0))
    return best


def importance_share(log_weights: ArrayLike) -> float:
    """Share of points still effective under importance weights ``exp(log_weights)``:
    ``(sum w)^2 / (n sum w^2)`` in [1/n, 1] (Kish's effective sample size over ``n``).

    1 when every point weighs the same, ``1/n`` when one point carries all the weight;
    0 when no weight is a finite number.

    Examples
    --------
    >>> importance_share([0.0, 0.0, 0.0, 0.0])
    1.0
    >>> round(importance_share([0.0, -50.0, -50.0, -50.0]), 6)
    0.25
    """
    lw = np.asarray(log_weights, dtype=np.float64).reshape(-1)
    if lw.size == 0:
        return 1.0
    if np.isnan(lw).any() or not np.isfinite(lw.max()):
        return 0.0
    w = np.exp(lw - lw.max())
    return float(w.sum() ** 2 / (lw.size * (w * w).sum()))


def sampler_schedule(
    schedule: str, burn_in: int, thin: int, log_weights: NDArray[np.float64] | None
) -> tuple[int, int]:
    """The burn-in and thinning of one answer's sampler run: ``(burn_in, thin)``.

    ``"fixed"`` gives every answer the configured run. ``"adaptive"`` looks first at how
    far the new answer moved the posterior: the chains' points follow the posterior of
    the answers before it, so the new answer's likelihood at each point
    (``log_weights``) is the importance weight that turns them into draws of the new
    posterior. When those weights keep at least :data:`MOVED_LITTLE` of the chains
    effective (:func:`importance_share`), the chains already stand almost where the
    new posterior puts them: a short run (:data:`SHORT_BURN_IN` burn-in, draws
    :data:`SHORT_THIN` iterations apart, never more than the configured run) moves them
    that little way and decorrelates the draws, with ``sigma`` as the last run adapted
    it and the proposal's shape from the chains' spread as always. Otherwise (a
    surprising answer, an answer on terrain no answer spoke of yet, a replay after an
    edit that changes much) the configured run, as when ``log_weights`` is None: the
    first informative answer, whose chains start from the prior with an untuned ``sigma``,
    and with fewer than 20 chains, too few to weigh.
    """
    if schedule not in SCHEDULES:
        raise ValueError(f"schedule must be one of {', '.join(SCHEDULES)}; got {schedule!r}.")
    if schedule == "fixed" or log_weights is None or np.size(log_weights) < _MIN_WEIGHED_CHAINS:
        return burn_in, thin
    if importance_share(log_weights) >= MOVED_LITTLE:
        return min(SHORT_BURN_IN, burn_in), min(SHORT_THIN, thin)
    return burn_in, thin


class SamplingBelief:
    """Posterior samples of the expert's unit-norm reward weights.

    Parameters
    ----------
    n_features
        G, the number of feature groups.
    seed
        Seeds every random number of this belief (with the number of answers).
    n_samples
        M, the number of posterior samples kept.
    beta, delta
        The user model (:class:`SoftmaxUser`); ``delta > 0`` allows "equal".
    identifiable
        Sample on the span of the candidates' feature differences (see the module
        docstring); ``False`` samples the whole sphere as APReL does.
    infer_beta
        Also sample beta, with a log-normal prior around ``beta``.
    relative
        The features are path-integral metres and the weights minus costs per
        metre: answers follow the log ratio of the two paths' costs, and every
        informed weight is negative (see "Robust model" in the module docstring).
    lapse
        Probability that an answer is a random click on A or B, in [0, 1).
    infer_delta
        Also sample the "about equal" margin, with a log-normal prior around ``delta``.
    max_ratio
        Relative model: no cost per metre is more than this many times another
        (None: any ratio).
    response_time
        Relative model: also take each strict answer's response time as
        evidence of how clear the preference was (a drift-diffusion model,
        :meth:`SamplingBelief._time_loglik`); times go to :meth:`update`.
    prior_blocks, prior_correlation
        Relative model: features with the same block label have a priori
        correlated costs (correlation ``prior_correlation`` of their log-odds),
        e.g. every way of being hidden from the adversary; an uninformed feature
        then follows the others of its block.
    draws_per_chain, burn_in, thin
        The sampler's schedule per answer.
    schedule
        ``"fixed"``: every answer runs ``burn_in + draws_per_chain * thin`` iterations;
        ``"adaptive"``: a short run where the answer moved the posterior little
        (:func:`sampler_schedule`).

    Examples
    --------
    >>> phi = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]])
    >>> b = SamplingBelief(2, seed=0, n_samples=200).update(phi, [(0, 1, "a")] * 5)
    >>> bool(b.mean[0] > b.mean[1]), b.centred
    (True, True)
    """

    def __init__(
        self,
        n_features: int,
        *,
        seed: int = 0,
        n_samples: int = 1000,
        beta: float = DEFAULT_BETA,
        delta: float = DEFAULT_DELTA,
        identifiable: bool = True,
        infer_beta: bool = False,
        draws_per_chain: int = 2,
        burn_in: int = 20,
        thin: int = 25,
        relative: bool = False,
        lapse: float = 0.0,
        infer_delta: bool = False,
        max_ratio: float | None = None,
        prior_blocks: Sequence[int] | None = None,
        prior_correlation: float = 0.0,
        response_time: bool = False,
        schedule: str = "fixed",
    ) -> None:
        if int(n_features) < 1:
            raise ValueError(f"A belief needs at least one feature; got n_features={n_features}.")
        if int(n_samples) < 1:
            raise ValueError(f"n_samples must be at least 1; got {n_samples}.")
        if int(draws_per_chain) < 1 or int(burn_in) < 0 or int(thin) < 1:
            raise ValueError("draws_per_chain and thin must be >= 1 and burn_in >= 0.")
        if schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {', '.join(SCHEDULES)}; got {schedule!r}.")
        if not (np.isfinite(lapse) and 0.0 <= float(lapse) < 1.0):
            raise ValueError(f"lapse must be a probability in [0, 1); got {lapse}.")
        if max_ratio is not None and not (np.isfinite(max_ratio) and max_ratio > 1 and relative):
            raise ValueError(
                f"max_ratio must be a number > 1, with the relative model; got {max_ratio}."
            )
        if infer_delta and delta <= 0:
            raise ValueError("infer_delta needs a weak-comparison model: give delta > 0.")
        self.n_features = int(n_features)
        self.seed = int(seed)
        self.n_samples = int(n_samples)
        self.user = SoftmaxUser(beta=beta, delta=delta)
        self.identifiable = bool(identifiable)
        self.infer_beta = bool(infer_beta)
        self.relative = bool(relative)
        self.lapse = float(lapse)
        self.infer_delta = bool(infer_delta)
        self.max_ratio = None if max_ratio is None else float(max_ratio)
        if response_time and not relative:
            raise ValueError("response_time evidence needs the relative model (metres features).")
        self.response_time = bool(response_time)
        self._log_decision: NDArray[np.float64] | None = None
        if not (np.isfinite(prior_correlation) and 0.0 <= prior_correlation < 1.0):
            raise ValueError(f"prior_correlation must be in [0, 1); got {prior_correlation}.")
        if prior_blocks is not None and len(prior_blocks) != int(n_features):
            raise ValueError(
                f"prior_blocks names {len(prior_blocks)} features; the belief has {n_features}."
            )
        blocks = np.arange(int(n_features)) if prior_blocks is None else np.asarray(prior_blocks)
        same = (blocks[:, None] == blocks[None, :]).astype(np.float64)
        cov = _COST_PRIOR_SD**2 * (
            (1.0 - prior_correlation) * np.eye(int(n_features)) + prior_correlation * same
        )
        self._prior_chol = np.linalg.cholesky(cov)
        self._prior_precision = np.linalg.inv(cov)
        self.prior_correlation = float(prior_correlation)
        self.draws_per_chain = int(draws_per_chain)
        self.n_chains = math.ceil(self.n_samples / self.draws_per_chain)
        self.burn_in = int(burn_in)
        self.thin = int(thin)
        self.schedule = str(schedule)
        self._features: NDArray[np.float64] | None = None
        self._answers: list[Answer] = []
        self._times: list[float | None] = []
        self._basis = np.eye(self.n_features)
        self._uninformed: tuple[int, ...] = ()
        self._state = self._prior_state(self.n_features)
        self._history: list[_ChainState | None] = [self._state]
        """``_history[n]``: the chains after ``n`` answers, without their samples (kept small);
        undo and edits restart there. None where unknown (a belief rebuilt by
        :meth:`from_chain` knows only the state it was given)."""
        self._samples: NDArray[np.float64] | None = None

    # ------------------------------------------------------------------ results
    @property
    def answers(self) -> list[Answer]:
        """Every answer this belief has seen, skips included."""
        return list(self._answers)

    @property
    def n_answers(self) -> int:
        return len(self._answers)

    @property
    def features(self) -> NDArray[np.float64] | None:
        """(K, G) the candidates' features of the last update (None before it)."""
        return self._features

    @property
    def samples(self) -> NDArray[np.float64]:
        """(M, G) posterior samples of the weights, each of unit norm."""
        if self._samples is None:
            s = self._state
            assert s.draws is not None  # the current state always has its samples
            z = s.draws.reshape(-1, s.draws.shape[-1])[: self.n_samples]
            w = z @ self._basis.T
            w.setflags(write=False)
            self._samples = w
        return self._samples

    @property
    def beta_samples(self) -> NDArray[np.float64]:
        """(M,) the rationality of each sample (all equal to ``beta`` unless inferred)."""
        draws_lb = self._state.draws_log_beta
        assert draws_lb is not None  # the current state always has its samples
        lb = draws_lb.reshape(-1)[: self.n_samples]
        return np.exp(lb)

    @property
    def delta_samples(self) -> NDArray[np.float64]:
        """(M,) the "about equal" margin of each sample (all equal to ``delta`` unless inferred):
        log-odds units, or a relative cost difference for the relative model."""
        draws = self._state.draws_log_delta
        if draws is None:
            return np.full(self.n_samples, self.user.delta)
        return np.exp(draws.reshape(-1)[: self.n_samples])

    @property
    def mean(self) -> NDArray[np.float64]:
        """(G,) the normalised mean of the samples (unit norm).

        When the samples cancel (a belief symmetric about the origin, e.g. two
        candidates judged "about equal"), their mean has no direction; the
        principal axis of the samples stands in, signed so that its largest
        component is positive, and ``convergence`` (near 0) says how little it means.
        """
        m = self.samples.mean(axis=0)
        norm = float(np.linalg.norm(m))
        if norm > 1e-12:
            return m / norm
        _, vectors = np.linalg.eigh(self.samples.T @ self.samples)
        axis = vectors[:, -1]
        return axis if axis[np.argmax(np.abs(axis))] > 0 else -axis

    @property
    def std(self) -> NDArray[np.float64]:
        """(G,) per-group standard deviation of the samples."""
        return self.samples.std(axis=0)

    @property
    def convergence(self) -> float:
        """Mean resultant length of the samples in [0, 1]: 0 spread over the sphere, 1 collapsed."""
        return min(1.0, float(np.linalg.norm(self.samples.mean(axis=0))))

    @property
    def ess(self) -> float:
        """Effective sample size of the last update (``n_samples`` for exact prior draws)."""
        return float(min(self._state.ess, self.n_samples))

    @property
    def acceptance(self) -> float:
        """Metropolis-Hastings acceptance rate while recording the last samples."""
        return self._state.acceptance

    @property
    def centred(self) -> bool:
        """Whether the weights are orthogonal to the all-ones direction (sum to zero)."""
        if not self.identifiable or self._features is None:
            return False
        ones = np.ones(self.n_features) / math.sqrt(self.n_features)
        return bool(np.linalg.norm(self._basis.T @ ones) < 1e-8)

    @property
    def uninformed_groups(self) -> tuple[int, ...]:
        """Indices of groups whose share is the same in every candidate: no answer informs them."""
        return self._uninformed

    @property
    def basis(self) -> NDArray[np.float64]:
        """(G, r) orthonormal basis of the subspace the chains live in (weights = points @ basis.T)."""
        return self._basis

    @property
    def rank(self) -> int:
        """Dimension of the space the samples live in."""
        return int(self._basis.shape[1])

    def rewards(self, features: ArrayLike) -> NDArray[np.float64]:
        """(M, K) each sample's reward of each candidate: ``w_m . phi_k``, or minus its
        log cost ``-log(-w_m . phi_k)`` for the relative model, so that a choice
        follows ``beta`` times a difference of rewards either way."""
        phi = np.asarray(features, dtype=np.float64)
        r = self.samples @ phi.T
        if self.relative:
            return -np.log(np.maximum(-r, _MIN_COST))
        return r

    def utilities(self, features: ArrayLike) -> NDArray[np.float64]:
        """(M, K) ``beta_m * reward_m(phi_k)``: each sample's scaled reward of each candidate."""
        return self.rewards(features) * self.beta_samples[:, None]

    def summary(self, group_names: Sequence[str]) -> dict[str, object]:
        """The belief as the API reports it: mean, std per group, convergence, centring."""
        if len(group_names) != self.n_features:
            raise ValueError(
                f"{len(group_names)} group names given for a belief over {self.n_features} features."
            )
        mean, std = self.mean, self.std
        beta = self.beta_samples
        return {
            "features": list(group_names),
            "mean": {g: float(v) for g, v in zip(group_names, mean, strict=True)},
            "std": {g: float(v) for g, v in zip(group_names, std, strict=True)},
            "n_answers": self.n_answers,
            "convergence": self.convergence,
            "centred": self.centred,
            "uninformed": [group_names[k] for k in self.uninformed_groups],
            "ess": self.ess,
            "rationality": {
                "beta": float(np.exp(np.log(beta).mean())),
                "inferred": self.infer_beta,
                "beta_q10_q90": [float(v) for v in np.quantile(beta, [0.1, 0.9])],
            },
            "lapse": self.lapse,
            "equal_margin": float(np.exp(np.log(self.delta_samples).mean()))
            if self.user.weak
            else 0.0,
        }

    # ------------------------------------------------------------------ sharing
    def chain_bytes(self) -> bytes:
        """The chains' state after the answers so far, with their samples, as compact bytes.

        With :meth:`from_chain`, another process (or a later one) continues this
        belief exactly where it is, bit for bit, without replaying the answers:
        about ``8 * C * r * (S + 1)`` bytes (C chains, r dimensions, S draws per
        chain; some 50 kB for the defaults on five groups). The bytes carry a
        digest of the configuration, features, answers and times they follow.
        """
        if self._features is None:
            raise ValueError("A belief before any update has no chains worth sharing.")
        state = self._state
        assert state.draws is not None and state.draws_log_beta is not None
        arrays: dict[str, NDArray[np.generic]] = {
            "digest": np.frombuffer(self._chain_digest(self._features, self._answers), np.uint8),
            "scalars": np.array(
                [state.sigma, state.sigma_beta, state.ess, state.acceptance], np.float64
            ),
            "z": state.z,
            "log_beta": state.log_beta,
            "draws": state.draws,
            "draws_log_beta": state.draws_log_beta,
        }
        if state.log_delta is not None and state.draws_log_delta is not None:
            arrays["log_delta"] = state.log_delta
            arrays["draws_log_delta"] = state.draws_log_delta
        buf = io.BytesIO()
        np.savez(buf, **arrays)  # type: ignore[arg-type]  # numpy's stub wants positional arrays
        return buf.getvalue()

    def from_chain(
        self,
        features: ArrayLike,
        answers: Sequence[Answer | tuple[int, int, str]],
        data: bytes,
        times: Sequence[float | None] | None = None,
    ) -> SamplingBelief:
        """The belief after ``answers`` on ``features``, from the :meth:`chain_bytes` of a belief
        configured as this one after exactly those answers (and times).

        Equal, bit for bit, to ``self.update(features, answers, times)`` replayed from the
        prior, and continues the same way; undoing past the given state replays.
        Raises ``ValueError`` when ``data`` was made from other answers, features or
        configuration, or is not a chain state.
        """
        phi = np.array(features, dtype=np.float64)
        if phi.ndim != 2 or phi.shape[1] != self.n_features:
            raise ValueError(
                f"features must be a (K, {self.n_features}) array; got shape {phi.shape}."
            )
        new = as_answers(answers, phi.shape[0])
        secs = _as_times(times, len(new)) if self.response_time else [None] * len(new)
        out = self._copy()
        out._set_features(phi)
        prior = out._state
        phi.setflags(write=False)
        out._features = phi
        out._answers = list(new)
        out._times = list(secs)
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                stored = {k: np.array(npz[k]) for k in npz.files}
        except (OSError, ValueError, EOFError) as exc:
            raise ValueError(f"These bytes are not a belief's chain state: {exc}") from None
        if bytes(stored.get("digest", np.zeros(0, np.uint8))) != out._chain_digest(phi, new):
            raise ValueError(
                "This chain state follows other answers, features or settings than these."
            )
        c, r = out.n_chains, out._basis.shape[1]
        z = stored["z"]
        if z.shape != (c, r) or stored["draws"].shape != (self.draws_per_chain, c, r):
            raise ValueError(f"This chain state has chains of shape {z.shape}, not {(c, r)}.")
        sigma, sigma_beta, ess, acceptance = (float(v) for v in stored["scalars"])
        state = _ChainState(
            z=z,
            log_beta=stored["log_beta"],
            sigma=sigma,
            sigma_beta=sigma_beta,
            draws=stored["draws"],
            draws_log_beta=stored["draws_log_beta"],
            ess=ess,
            acceptance=acceptance,
            log_delta=stored.get("log_delta"),
            draws_log_delta=stored.get("draws_log_delta"),
        )
        n = len(new)
        out._history = [state] if n == 0 else [prior, *([None] * (n - 1)), state]
        out._state = state
        out._samples = None
        return out

    def _chain_digest(self, phi: NDArray[np.float64], answers: Sequence[Answer]) -> bytes:
        """SHA-256 of what the chains follow: the settings, the features, the answers, the times."""
        h = hashlib.sha256()
        settings = {
            k: v
            for k, v in sorted(vars(self).items())
            if not k.startswith("_") and (v is None or isinstance(v, bool | int | float | str))
        }
        h.update(repr((type(self).__name__, SAMPLER_VERSION, settings)).encode())
        h.update(repr((self.user.beta, self.user.delta)).encode())
        h.update(self._prior_precision.tobytes())
        h.update(repr(phi.shape).encode())
        h.update(np.ascontiguousarray(phi, np.float64).tobytes())
        h.update(repr([(a.i, a.j, a.choice) for a in answers]).encode())
        h.update(repr(self._times if self.response_time else None).encode())
        return h.digest()

    # ------------------------------------------------------------------ update
    def update(
        self,
        features: ArrayLike,
        answers: Sequence[Answer | tuple[int, int, str]],
        times: Sequence[float | None] | None = None,
        *,
        pause: Callable[[], None] | None = None,
    ) -> SamplingBelief:
        """The belief after ``answers`` (all of them, oldest first) on candidates ``features``.

        Parameters
        ----------
        features
            (K, G) the candidates' features.
        answers
            ``(i, j, choice)`` for every answer so far, skips included.
        times
            Seconds each answer took (None where unknown); used as evidence
            only by a belief with ``response_time=True``.
        pause
            Called before each of the sampler's iterations: it may wait (work that
            matters more runs meanwhile; the result is the same) or raise to give
            the update up (``self`` is unchanged either way).

        Returns
        -------
        A new belief; ``self`` is unchanged. Each answer after the prefix shared
        with the current answers costs one sampler run.
        """
        phi = np.array(features, dtype=np.float64)
        if phi.ndim != 2 or phi.shape[1] != self.n_features:
            raise ValueError(
                f"features must be a (K, {self.n_features}) array; got shape {phi.shape}."
            )
        if not np.all(np.isfinite(phi)):
            raise ValueError("features must be finite numbers.")
        new = as_answers(answers, phi.shape[0])
        secs = _as_times(times, len(new)) if self.response_time else [None] * len(new)
        new_keyed = list(zip(new, secs, strict=True))
        out = self._copy()
        same_features = self._features is not None and np.array_equal(self._features, phi)
        start = 0
        if same_features:
            old_keyed = list(zip(self._answers, self._times, strict=True))
            while (
                start < min(len(new), len(self._answers)) and new_keyed[start] == old_keyed[start]
            ):
                start += 1
            if self._history[start] is None:
                start = 0  # a state before the one a chain state gave: replay from the prior
            out._history = self._history[: start + 1]
        else:
            out._set_features(phi)
            out._history = [out._state]
        phi.setflags(write=False)
        out._features = phi
        rows = phi @ out._basis
        out._times = list(secs)
        if any(a.choice != "skip" for a in new[start:]):
            # A sampler run follows: it continues the chains, which the light state holds.
            held = out._history[start]
            assert held is not None  # start is where a state is held (see above)
            out._state = held
        elif same_features and start == len(self._answers):
            out._state = self._state  # nothing new to learn: the current samples stand
        else:
            out._state = out._full_state(rows, new, start, pause)
        for n in range(start + 1, len(new) + 1):
            if new[n - 1].choice != "skip":
                out._state = out._step(out._state, rows, new[:n], pause)
            out._history.append(_light(out._state))
        out._answers = list(new)
        out._samples = None
        return out

    def _full_state(
        self,
        rows: NDArray[np.float64],
        answers: list[Answer],
        n: int,
        pause: Callable[[], None] | None = None,
    ) -> _ChainState:
        """The state after ``answers[:n]`` with its samples, from the (light) history."""
        # Skips leave the state as it was: redo the last informative step, unless a state
        # with its samples is held on the way (the prior, or one given by from_chain).
        q = n
        while True:
            held = self._history[q]
            if held is not None and held.draws is not None:
                return held
            if q == 0 or answers[q - 1].choice != "skip":
                break
            q -= 1
        prev = self._history[q - 1]
        assert prev is not None  # the states after the one from_chain gave are all known
        return self._step(prev, rows, answers[:q], pause)

    def _step(
        self,
        prev: _ChainState,
        rows: NDArray[np.float64],
        answers: Sequence[Answer],
        pause: Callable[[], None] | None = None,
    ) -> _ChainState:
        """The chains after the last of ``answers`` (not a skip), from ``prev``, the chains
        after the others: its schedule (:func:`sampler_schedule`), then its sampler run."""
        n = len(answers)
        ev = self.evidence(rows, answers, self._times)
        log_weights = None
        if self.schedule != "fixed" and any(a.choice != "skip" for a in answers[:-1]):
            log_weights = self._answer_weights(prev, rows, answers[-1], n)
        burn_in, thin = sampler_schedule(self.schedule, self.burn_in, self.thin, log_weights)
        return self._sample(prev, ev, n, pause, burn_in=burn_in, thin=thin)

    def _answer_weights(
        self, prev: _ChainState, rows: NDArray[np.float64], answer: Answer, n: int
    ) -> NDArray[np.float64]:
        """(C,) log-likelihood of one answer (the ``n``-th) at each chain's point of ``prev``:
        the importance weights that take the chains from the posterior before it to the one after."""
        times = [self._times[n - 1] if n - 1 < len(self._times) else None]
        ev = self.evidence(rows, [answer], times)
        self._set_decision_times(ev)
        _, direction = self.radial(prev.z)
        x, y = self.margins(direction, ev)
        return self.answer_loglik(x, y, prev.log_beta, prev.log_delta)

    def _set_decision_times(self, ev: Evidence) -> None:
        """The log decision times of ``ev``'s strict answers, which the likelihood reads."""
        self._log_decision = None
        if self.response_time and ev.seconds is not None:
            decision = ev.seconds - DDM_NON_DECISION_S
            self._log_decision = np.where(
                np.isfinite(decision), np.log(np.maximum(decision, 0.05)), np.nan
            )

    def _copy(self) -> SamplingBelief:
        out = object.__new__(SamplingBelief)
        out.__dict__.update(self.__dict__)
        out._answers = list(self._answers)
        out._times = list(self._times)
        out._history = list(self._history)
        return out

    def _set_features(self, phi: NDArray[np.float64]) -> None:
        g = self.n_features
        spread = np.ptp(phi, axis=0) if phi.shape[0] else np.zeros(g)
        self._uninformed = tuple(int(k) for k in np.nonzero(spread <= 1e-12)[0])
        if self.relative:
            # The chains move every feature's cost (the length is identifiable, no
            # centring); an uninformed one keeps its prior, tied to its block's.
            if len(self._uninformed) == g:
                raise ValueError(
                    "Every candidate has the same features, so no answer can say anything "
                    "about the weights; make candidates that differ in terrain."
                )
            self._basis = np.eye(g)
        elif self.identifiable:
            diffs = phi - phi.mean(axis=0)
            _, sv, vt = np.linalg.svd(diffs, full_matrices=False)
            tol = 1e-9 * max(1.0, float(sv[0]) if sv.size else 0.0)
            r = int((sv > tol).sum())
            if r == 0:
                raise ValueError(
                    "Every candidate has the same features, so no answer can say anything "
                    "about the weights; make candidates that differ in terrain."
                )
            self._basis = np.ascontiguousarray(vt[:r].T)
        else:
            self._basis = np.eye(g)
        self._state = self._prior_state(self._basis.shape[1])

    def evidence(
        self,
        rows: NDArray[np.float64],
        answers: Sequence[Answer],
        times: Sequence[float | None] | None = None,
    ) -> Evidence:
        """The answers as the likelihood reads them: ``rows`` (K, r) are the candidates'
        features in subspace coordinates (``features @ basis``), ``times[n]`` the response
        time of ``answers[n]`` (None or missing: unknown)."""
        r = rows.shape[1]
        strict = [
            rows[a.i] - rows[a.j] if a.choice == "a" else rows[a.j] - rows[a.i]
            for a in answers
            if a.choice in ("a", "b")
        ]
        equal = [rows[a.i] - rows[a.j] for a in answers if a.choice == "equal"]
        if equal and not self.user.weak:
            raise ValueError(
                "An 'equal' answer needs a weak-comparison user model; create the belief with delta > 0."
            )
        if not self.relative:
            return Evidence(
                strict=np.array(strict).reshape(-1, r),
                equal=np.array(equal).reshape(-1, r),
            )
        named = sorted({k for a in answers if a.choice != "skip" for k in (a.i, a.j)})
        row_of = {k: n for n, k in enumerate(named)}
        pairs = [
            (a.i, a.j) if a.choice == "a" else (a.j, a.i) for a in answers if a.choice in ("a", "b")
        ]
        known = list(times or [])
        secs = [
            known[n] if n < len(known) else None
            for n, a in enumerate(answers)
            if a.choice in ("a", "b")
        ]
        eq = [(a.i, a.j) for a in answers if a.choice == "equal"]
        idx = lambda ks: np.array([row_of[k] for k in ks], np.intp)  # noqa: E731
        return Evidence(
            strict=np.zeros((0, r)),
            equal=np.zeros((0, r)),
            rows=np.ascontiguousarray(rows[named]).reshape(-1, r),
            win=idx(p[0] for p in pairs),
            lose=idx(p[1] for p in pairs),
            eq_i=idx(p[0] for p in eq),
            eq_j=idx(p[1] for p in eq),
            seconds=np.array([np.nan if t is None else t for t in secs], np.float64),
        )

    # ------------------------------------------------------------------ sampler
    def _prior_state(self, r: int) -> _ChainState:
        rng = np.random.default_rng([self.seed, 0])
        c, s = self.n_chains, self.draws_per_chain
        z = self.draw_prior(rng, (c,), r)
        draws = self.draw_prior(rng, (s, c), r)
        if self.relative:
            draws = self.direction(draws)
        lb0 = math.log(self.user.beta)
        if self.infer_beta:
            log_beta = lb0 + LOG_BETA_PRIOR_SD * rng.standard_normal(c)
            draws_lb = lb0 + LOG_BETA_PRIOR_SD * rng.standard_normal((s, c))
        else:
            log_beta = np.full(c, lb0)
            draws_lb = np.full((s, c), lb0)
        log_delta = draws_ld = None
        if self.infer_delta:
            ld0 = math.log(self.user.delta)
            log_delta = ld0 + LOG_DELTA_PRIOR_SD * rng.standard_normal(c)
            draws_ld = ld0 + LOG_DELTA_PRIOR_SD * rng.standard_normal((s, c))
        return _ChainState(
            z=z,
            log_beta=log_beta,
            sigma=1.0,
            sigma_beta=0.5,
            draws=draws,
            draws_log_beta=draws_lb,
            ess=float(s * c),
            acceptance=1.0,
            log_delta=log_delta,
            draws_log_delta=draws_ld,
        )

    def draw_prior(
        self, rng: np.random.Generator, shape: tuple[int, ...], r: int
    ) -> NDArray[np.float64]:
        """(*shape, r) chain points drawn from the prior: for the relative model the log-odds
        of each cost per metre (see :meth:`radial`), otherwise unit vectors."""
        if self.relative:
            return rng.standard_normal((*shape, r)) @ self._prior_chol.T
        return uniform_on_sphere(rng, shape, r)

    def margins(
        self, z: NDArray[np.float64], ev: Evidence
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Unscaled reward differences at each chain's direction ``z`` (C, r): winner minus
        loser and i minus j, (C, n) each; for the relative model transposed, (n, C)."""
        if not self.relative:
            return z @ ev.strict.T, z @ ev.equal.T
        assert ev.rows is not None and ev.win is not None and ev.lose is not None
        assert ev.eq_i is not None and ev.eq_j is not None
        # (K', C): gathering whole rows is much faster than columns.
        cost = np.ascontiguousarray(-(ev.rows @ z.T))  # the product comes out column-major
        log_cost = np.log(np.maximum(cost, _MIN_COST, out=cost), out=cost)
        return log_cost[ev.lose] - log_cost[ev.win], log_cost[ev.eq_j] - log_cost[ev.eq_i]

    def _loglik_margins(
        self,
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        log_beta: NDArray[np.float64],
        log_delta: NDArray[np.float64] | None,
    ) -> NDArray[np.float64]:
        """(C,) log-likelihood of the answers from their margins, plus the priors of beta and delta."""
        return self.answer_loglik(x, y, log_beta, log_delta) + self._scalar_prior(
            log_beta, log_delta
        )

    def answer_loglik(
        self,
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        log_beta: NDArray[np.float64],
        log_delta: NDArray[np.float64] | None,
    ) -> NDArray[np.float64]:
        """(C,) log-likelihood of the answers from their :meth:`margins` at each chain's
        rationality and margin, without their priors (a sum over the answers, so one
        answer per column gives each answer's own)."""
        if self.relative:
            return self._loglik_relative(x, y, log_beta, log_delta)
        beta = np.exp(log_beta)[:, None]
        if log_delta is None:
            d: float | NDArray[np.float64] = self.user.delta
        else:
            d = np.exp(log_delta)[:, None]
        ll = np.zeros(x.shape[0])
        eps = self.lapse
        if x.shape[1]:
            if eps > 0:
                # log(eps / 2 + (1 - eps) sigmoid(t)): a random click explains any answer.
                p = 1.0 / (1.0 + np.exp(np.minimum(d - beta * x, 700.0)))
                ll += np.log(0.5 * eps + (1.0 - eps) * p).sum(axis=1)
            else:
                ll += log_sigmoid(beta * x - d).sum(axis=1)
        if y.shape[1]:
            t = beta * y
            eq = log_sigmoid(t - d) + log_sigmoid(-t - d)
            ll += eq.sum(axis=1)
            if log_delta is None:
                ll += y.shape[1] * math.log(math.expm1(2.0 * self.user.delta))
            else:
                two_d = 2.0 * np.exp(log_delta)
                ll += y.shape[1] * (two_d + np.log(-np.expm1(-two_d)))  # log(e^2d - 1), stably
            if eps > 0:
                ll += y.shape[1] * math.log1p(-eps)
        return ll

    def _scalar_prior(
        self, log_beta: NDArray[np.float64], log_delta: NDArray[np.float64] | None
    ) -> NDArray[np.float64] | float:
        """Log-normal prior densities of the inferred rationality and margin (up to constants)."""
        out: NDArray[np.float64] | float = 0.0
        if self.infer_beta:
            out = out - 0.5 * ((log_beta - math.log(self.user.beta)) / LOG_BETA_PRIOR_SD) ** 2
        if log_delta is not None:
            out = out - 0.5 * ((log_delta - math.log(self.user.delta)) / LOG_DELTA_PRIOR_SD) ** 2
        return out

    def _loglik_relative(
        self,
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        log_beta: NDArray[np.float64],
        log_delta: NDArray[np.float64] | None,
    ) -> NDArray[np.float64]:
        """The relative model's log-likelihood: "equal" below a margin, logistic choice above it.

        With ``x`` the log cost ratio (loser over winner), margin ``m`` and
        ``q = sigmoid(s (|x| - m))`` the chance the pair looks different
        (``s = EQUAL_SHARPNESS / m``): ``P(win) = lapse / 2 + (1 - lapse) q sigmoid(beta x)``
        and ``P(equal) = (1 - lapse) (1 - q)``. The margin explains the "equal"
        answers, the rationality the strict ones, so neither drags the other.
        """
        # x, y are (n, C): one row per answer, one column per chain.
        beta, m, sharp = self.relative_scales(log_beta, log_delta)
        ll = np.zeros(x.shape[1])
        if x.shape[0] and self.lapse > 0 and COMPILED_ROWS:
            # The same numbers in one compiled pass per answer (the sampler's most frequent work).
            c = x.shape[1]
            rows = np.empty_like(x)
            strict_rows(
                np.ascontiguousarray(x), np.zeros(x.shape[0], np.intp), beta.reshape(1, c),
                np.broadcast_to(np.asarray(m, np.float64), (c,)).reshape(1, c).copy(),
                np.broadcast_to(np.asarray(sharp, np.float64), (c,)).reshape(1, c).copy(),
                self.lapse, self.user.weak, rows,
            )  # fmt: skip
            ll += rows.sum(axis=0)
        elif x.shape[0]:
            ll += self.strict_log_p(x, beta, m, sharp).sum(axis=0)
        if y.shape[0]:
            ll += self.equal_log_p(y, m, sharp).sum(axis=0)
            if self.lapse > 0:
                ll += y.shape[0] * self.equal_lapse_log
        if self.response_time and self._log_decision is not None and x.shape[0]:
            ll += self._time_loglik(beta * np.abs(x))
        return ll

    def relative_scales(
        self, log_beta: NDArray[np.float64], log_delta: NDArray[np.float64] | None
    ) -> tuple[NDArray[np.float64], Any, Any]:
        """The relative model's rationality ``beta``, margin ``m`` and "equal" sharpness of
        log rationalities and margins (the configured margin when ``log_delta`` is None):
        the arguments of :meth:`strict_log_p` and :meth:`equal_log_p`."""
        beta = np.exp(log_beta)
        m: float | NDArray[np.float64] = self.user.delta if log_delta is None else np.exp(log_delta)
        sharp = _EQUAL_SHARPNESS / m if self.user.weak else 0.0
        return beta, m, sharp

    def strict_log_p(
        self,
        x: NDArray[np.float64],
        beta: Any,
        m: Any,
        sharp: Any,
        *,
        abs_x: NDArray[np.float64] | None = None,
        out: NDArray[np.float64] | None = None,
        scratch: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The relative model's log-probability of each strict answer (elementwise) from its
        margin ``x``, the log cost ratio loser over winner, at :meth:`relative_scales`
        ``beta, m, sharp`` (each broadcasting to ``x``; see :meth:`_loglik_relative`).

        ``abs_x`` is ``|x|`` when known; ``out`` and ``scratch`` (shaped as ``x``) receive
        the result and a temporary instead of new arrays. The same numbers either way."""
        eps = self.lapse
        if eps <= 0:
            log_p = log_sigmoid(beta * x)
            if self.user.weak:
                log_p = log_p + log_sigmoid(sharp * ((np.abs(x) if abs_x is None else abs_x) - m))
            return log_p
        # p = sigmoid(beta x) sigmoid(s (|x| - m)): two exponentials and one log.
        t = np.multiply(beta, x, out=out)
        np.negative(t, out=t)  # -(beta x) is (-beta) x to the last bit
        np.minimum(t, 700.0, out=t)
        p = np.exp(t, out=t)
        p += 1.0
        np.reciprocal(p, out=p)
        if self.user.weak:
            if abs_x is None:
                e = np.abs(x, out=scratch)
                np.subtract(m, e, out=e)
            else:
                e = np.subtract(m, abs_x, out=scratch)
            np.multiply(sharp, e, out=e)
            np.minimum(e, 700.0, out=e)
            np.exp(e, out=e)
            e += 1.0
            p /= e
        p *= 1.0 - eps
        p += 0.5 * eps
        return np.log(p, out=p)

    def equal_log_p(
        self,
        y: NDArray[np.float64],
        m: Any,
        sharp: Any,
        *,
        abs_y: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The relative model's log-probability of each "equal" answer (elementwise) from its
        margin ``y`` (``abs_y``: ``|y|`` when known), before the lapse's factor
        (:attr:`equal_lapse_log`, when the lapse is positive)."""
        return log_sigmoid(sharp * (m - (np.abs(y) if abs_y is None else abs_y)))

    @property
    def equal_lapse_log(self) -> float:
        """``log(1 - lapse)``: an "equal" answer is no random click (the relative model)."""
        return math.log1p(-self.lapse)

    def _time_loglik(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """(C,) log-likelihood of the strict answers' decision times given (n, C) ``|u| = beta |x|``.

        A drift-diffusion decision between bounds ``a`` apart with drift ``u / a``
        (so that the choice is logistic in ``u``) takes on average
        ``E[T] = a / (2 mu) tanh(a mu / 2)``, ``mu = u / a`` (``a^2 / 4`` at ``u = 0``):
        fast answers mean a clear preference, slow ones a close call (Li et al.,
        NeurIPS 2024; Shvartsman et al., UAI 2024). The observed time less the
        non-decision time is log-normal around it; a lapse has no time to tell.
        """
        assert self._log_decision is not None
        a = DDM_BOUNDARY
        mu = np.maximum(u / a, 1e-9)
        expected = np.where(mu * a > 1e-6, a / (2.0 * mu) * np.tanh(0.5 * a * mu), 0.25 * a * a)
        known = np.isfinite(self._log_decision)
        z = (self._log_decision[known, None] - np.log(expected[known])) / DDM_TIME_SD
        return (-0.5 * z**2).sum(axis=0)

    def _loglik(
        self,
        z: NDArray[np.float64],
        log_beta: NDArray[np.float64],
        ev: Evidence,
        log_delta: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """(C,) log-likelihood of the evidence at each chain's (w, beta[, delta]), plus the priors."""
        x, y = self.margins(z, ev)
        return self._loglik_margins(x, y, log_beta, log_delta)

    def direction(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Unit weights of chain points: ``v / |v|``, or for the relative model ``-c / |c|``
        with the costs per metre ``c = 1 + (max_ratio - 1) sigmoid(v)`` (``exp(v)`` unbounded)."""
        if not self.relative:
            return v / np.linalg.norm(v, axis=-1, keepdims=True)
        if self.max_ratio is None:
            cost = np.exp(np.clip(v, -50.0, 50.0))
        else:
            cost = 1.0 + (self.max_ratio - 1.0) / (1.0 + np.exp(-np.clip(v, -50.0, 50.0)))
        return -cost / np.linalg.norm(cost, axis=-1, keepdims=True)

    def radial(self, v: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(C,) prior log density of the chains' points ``v`` and (C, r) their unit weights.

        Thesis model: a radial density around ``|v| = 1`` (directions uniform on
        the sphere). Relative model: ``v`` are the log-odds of the costs per
        metre (every weight negative, no cost more than ``max_ratio`` times
        another), normal a priori; the likelihood sees only the direction, so
        the scale of the costs is left to the prior, and the chains never meet
        a wall of the orthant.
        """
        if self.relative:
            # The quadratic form as a product and a row sum: a three-operand einsum is
            # several times slower at this size (the sampler's most frequent call).
            prior = -0.5 * ((v @ self._prior_precision) * v).sum(axis=1)
            return prior, self.direction(v)
        norm = np.linalg.norm(v, axis=1)
        radial = -0.5 * ((norm - 1.0) / _RADIAL_SD) ** 2
        return radial, v / norm[:, None]

    def _log_target(
        self,
        v: NDArray[np.float64],
        log_beta: NDArray[np.float64],
        ev: Evidence,
        log_delta: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """(C,) log density of the chains' points ``v`` in R^r: radial part + likelihood of v/|v|."""
        radial, direction = self.radial(v)
        return radial + self._loglik(direction, log_beta, ev, log_delta)

    def _sample_joint(
        self,
        prev: _ChainState,
        ev: Evidence,
        n: int,
        pause: Callable[[], None] | None,
        burn_in: int,
        thin: int,
    ) -> _ChainState:
        """The relative model's sampler: costs, rationality and margin move together.

        One proposal per iteration in the joint space (the ensemble's covariance
        shapes it across all of them), so each iteration costs one likelihood.
        """
        rng = np.random.default_rng([self.seed, n])
        self._set_decision_times(ev)
        c, r = prev.z.shape
        parts = [prev.z]
        if self.infer_beta:
            parts.append(prev.log_beta[:, None])
        if prev.log_delta is not None:
            parts.append(prev.log_delta[:, None])
        v = np.hstack(parts)
        fixed_beta = prev.log_beta

        def split(
            pts: NDArray[np.float64],
        ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
            lb = pts[:, r] if self.infer_beta else fixed_beta
            ld = pts[:, -1] if prev.log_delta is not None else None
            return pts[:, :r], lb, ld

        # The same numbers in compiled passes between numpy's matrix products, where the
        # loops cover the model (see kernels.relative_target); else the numpy path.
        compiled = (
            COMPILED_SAMPLER
            and COMPILED_ROWS
            and self.lapse > 0
            and self._log_decision is None
            and c >= 2
            and r <= 128
        )
        make = self._compiled_target if compiled else self._numpy_target
        target = make(ev, r, v.shape[1], fixed_beta, prev.log_delta is not None)
        sigma = prev.sigma
        shape = _proposal_shape(v)
        ll = target(v)
        s = self.draws_per_chain
        draws = np.empty((s, c, r))
        draws_lb = np.empty((s, c))
        draws_ld = None if prev.log_delta is None else np.empty((s, c))
        acc = rec_acc = rec_total = 0
        for t in range(burn_in + s * thin):
            if pause is not None:
                pause()
            prop = v + sigma * (rng.standard_normal(v.shape) @ shape.T)
            ll_prop = target(prop)
            if compiled:
                n_acc = accept_rows(rng.random(int(c)), ll_prop, ll, prop, v)
            else:
                accept = np.log(rng.random(c)) < ll_prop - ll
                v[accept] = prop[accept]
                ll[accept] = ll_prop[accept]
                n_acc = int(accept.sum())
            if t < burn_in:
                acc += n_acc
                if (t + 1) % _ADAPT_EVERY == 0:
                    rate = acc / (_ADAPT_EVERY * c)
                    sigma = float(
                        np.clip(sigma * math.exp(2.0 * (rate - TARGET_ACCEPTANCE)), *_SIGMA_RANGE)
                    )
                    acc = 0
                continue
            rec_acc += n_acc
            rec_total += c
            k = t - burn_in + 1
            if k % thin == 0:
                z, lb, ld = split(v)
                draws[k // thin - 1] = self.direction(z)
                draws_lb[k // thin - 1] = lb
                if draws_ld is not None and ld is not None:
                    draws_ld[k // thin - 1] = ld
        z, lb, ld = split(v)
        return _ChainState(
            z=z.copy(),
            log_beta=np.array(lb, copy=True),
            sigma=sigma,
            sigma_beta=prev.sigma_beta,
            draws=draws,
            draws_log_beta=draws_lb,
            ess=effective_sample_size(draws),
            acceptance=rec_acc / max(rec_total, 1),
            log_delta=None if ld is None else ld.copy(),
            draws_log_delta=draws_ld,
        )

    def _numpy_target(
        self,
        ev: Evidence,
        r: int,
        width: int,
        fixed_log_beta: NDArray[np.float64],
        has_delta: bool,
    ) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
        """:meth:`_sample_joint`'s log target of (C, ``width``) joint points: the first ``r``
        coordinates the costs' log-odds, then the log rationality (when inferred, else
        ``fixed_log_beta``), then the log margin (``has_delta``)."""

        def target(pts: NDArray[np.float64]) -> NDArray[np.float64]:
            lb = pts[:, r] if self.infer_beta else fixed_log_beta
            ld = pts[:, -1] if has_delta else None
            prior, direction = self.radial(pts[:, :r])
            x, y = self.margins(direction, ev)
            return prior + self._loglik_margins(x, y, lb, ld)

        return target

    def _compiled_target(
        self,
        ev: Evidence,
        r: int,
        width: int,
        fixed_log_beta: NDArray[np.float64],
        has_delta: bool,
    ) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
        """:meth:`_numpy_target` in compiled passes:
        :func:`~backend.learning.kernels.relative_points` and
        :func:`~backend.learning.kernels.relative_target` around numpy's two matrix products
        (the prior's quadratic form, the paths' costs), the numpy path's numbers to the bit.
        Needs a positive lapse and no response times."""
        assert ev.rows is not None and ev.win is not None and ev.lose is not None
        assert ev.eq_i is not None and ev.eq_j is not None
        rows, win, lose, eq_i, eq_j = ev.rows, ev.win, ev.lose, ev.eq_i, ev.eq_j
        scalars = np.array(
            [
                self.lapse,
                self.user.delta,
                _EQUAL_SHARPNESS,
                _MIN_COST,
                eq_i.shape[0] * self.equal_lapse_log,
                math.log(self.user.beta),
                LOG_BETA_PRIOR_SD if self.infer_beta else 0.0,
                math.log(self.user.delta) if has_delta else 0.0,
                LOG_DELTA_PRIOR_SD if has_delta else 0.0,
            ]
        )
        beta_col = r if self.infer_beta else -1
        delta_col = width - 1 if has_delta else -1
        fixed = np.ascontiguousarray(fixed_log_beta, np.float64)
        precision = self._prior_precision
        max_ratio = 0.0 if self.max_ratio is None else self.max_ratio
        weak = self.user.weak

        def target(pts: NDArray[np.float64]) -> NDArray[np.float64]:
            c = pts.shape[0]
            direction = np.empty((c, r))
            prior = np.empty(c)
            relative_points(pts, r, pts[:, :r] @ precision, max_ratio, direction, prior)
            prod = np.ascontiguousarray(rows @ direction.T)
            out = np.empty(c)
            relative_target(
                prod, win, lose, eq_i, eq_j, pts, beta_col, delta_col, fixed, scalars, weak,
                prior, out,
            )  # fmt: skip
            return out

        return target

    def _sample(
        self,
        prev: _ChainState,
        ev: Evidence,
        n: int,
        pause: Callable[[], None] | None = None,
        *,
        burn_in: int | None = None,
        thin: int | None = None,
    ) -> _ChainState:
        """The chains after one more answer's sampler run from ``prev`` (see :meth:`update`):
        ``burn_in`` adapting iterations, then ``draws_per_chain`` draws ``thin`` apart (the
        configured ones when None)."""
        burn_in = self.burn_in if burn_in is None else burn_in
        thin = self.thin if thin is None else thin
        if self.relative:
            return self._sample_joint(prev, ev, n, pause, burn_in, thin)
        rng = np.random.default_rng([self.seed, n])
        z = prev.z.copy()
        log_beta = prev.log_beta.copy()
        log_delta = None if prev.log_delta is None else prev.log_delta.copy()
        c, r = z.shape
        sigma, sigma_b = prev.sigma, prev.sigma_beta
        shape = _proposal_shape(z)
        radial, direction = self.radial(z)
        x, y = self.margins(direction, ev)
        ll_w = self._loglik_margins(x, y, log_beta, log_delta)
        ll = radial + ll_w
        s = self.draws_per_chain
        draws = np.empty((s, c, r))
        draws_lb = np.empty((s, c))
        draws_ld = None if log_delta is None else np.empty((s, c))
        n_iter = burn_in + s * thin
        acc_w = acc_b = 0
        rec_acc = rec_total = 0
        scalars = self.infer_beta or log_delta is not None
        for t in range(n_iter):
            if pause is not None:
                pause()
            prop = z + sigma * (rng.standard_normal((c, r)) @ shape.T)
            radial_p, dir_p = self.radial(prop)
            x_p, y_p = self.margins(dir_p, ev)
            ll_prop = radial_p + self._loglik_margins(x_p, y_p, log_beta, log_delta)
            accept = np.log(rng.random(c)) < ll_prop - ll
            z[accept] = prop[accept]
            ll[accept] = ll_prop[accept]
            radial[accept] = radial_p[accept]
            x[accept] = x_p[accept]
            y[accept] = y_p[accept]
            n_acc = int(accept.sum())
            acc_w += n_acc
            if scalars:
                # beta (and the margin) move with w fixed: the margins need no new projection.
                prop_b = (
                    log_beta + sigma_b * rng.standard_normal(c) if self.infer_beta else log_beta
                )
                prop_d = None
                if log_delta is not None:
                    prop_d = log_delta + sigma_b * rng.standard_normal(c)
                ll_b = radial + self._loglik_margins(x, y, prop_b, prop_d)
                accept_b = np.log(rng.random(c)) < ll_b - ll
                log_beta = np.where(accept_b, prop_b, log_beta)
                if log_delta is not None and prop_d is not None:
                    log_delta = np.where(accept_b, prop_d, log_delta)
                ll[accept_b] = ll_b[accept_b]
                acc_b += int(accept_b.sum())
            if t < burn_in:
                if (t + 1) % _ADAPT_EVERY == 0:
                    # Robbins-Monro-like multiplicative tuning; frozen after burn-in.
                    rate = acc_w / (_ADAPT_EVERY * c)
                    sigma = float(
                        np.clip(sigma * math.exp(2.0 * (rate - TARGET_ACCEPTANCE)), *_SIGMA_RANGE)
                    )
                    rate_b = acc_b / (_ADAPT_EVERY * c)
                    sigma_b = float(
                        np.clip(
                            sigma_b * math.exp(2.0 * (rate_b - TARGET_ACCEPTANCE)), *_SIGMA_RANGE
                        )
                    )
                    acc_w = acc_b = 0
            else:
                rec_acc += n_acc
                rec_total += c
                k = t - burn_in + 1
                if k % thin == 0:
                    draws[k // thin - 1] = self.direction(z)
                    draws_lb[k // thin - 1] = log_beta
                    if draws_ld is not None and log_delta is not None:
                        draws_ld[k // thin - 1] = log_delta
        return _ChainState(
            z=z,
            log_beta=log_beta,
            sigma=sigma,
            sigma_beta=sigma_b,
            draws=draws,
            draws_log_beta=draws_lb,
            ess=effective_sample_size(draws),
            acceptance=rec_acc / max(rec_total, 1),
            log_delta=log_delta,
            draws_log_delta=draws_ld,
        )
