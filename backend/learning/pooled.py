"""One model of a study's annotators: a pooled belief that learns whom to trust.

A study shows every annotator the same candidate set, so all their answers
speak about one set of weights ``w``. Pooling them naively (:func:`fit_naive`:
one belief, one rationality) lets a careless annotator, who clicks at random,
drag the weights as far as a careful one. :func:`fit_pooled` instead fits a
hierarchical mixture (the crowd-labelling view of Dawid & Skene, "Maximum
Likelihood Estimation of Observer Error-Rates Using the EM Algorithm", 1979,
and of Raykar et al., "Learning from Crowds", JMLR 2010, with the rationality
per annotator of Ghosal et al., AAAI 2023):

- every annotator ``j`` is either *careful* or *random*, a priori careful with
  probability :data:`PRIOR_CAREFUL`;
- a careful annotator answers by the learner's own user model (the belief's
  likelihood, :class:`~backend.learning.belief.SamplingBelief`, with its lapse
  and "about equal" margin) at a rationality ``beta_j`` of their own
  (log-normal prior around the configuration's ``beta``), and the margin
  ``delta_j`` of their own when the configuration infers it;
- a random annotator's answers say nothing about ``w``: they follow the
  annotator's own frequencies of "a", "b" (and "equal") whatever the pair,
  with a uniform Dirichlet prior on them (so an annotator who always clicks
  "a" is as random as one who clicks either at random).

The annotator's class is summed out, so the posterior over ``(w, beta_j,
delta_j)`` is sampled by Metropolis-within-Gibbs on many chains side by side:
``w`` moves given the scalars (a random walk shaped by the chains' covariance,
as the belief's sampler does), then every annotator's scalars move at once,
accepted annotator by annotator (given ``w`` they are independent). The chains
start from the prior and the likelihood comes in by powers (sequential Monte
Carlo, :func:`_sample`), so the fit needs no earlier state: it is one run
over all the answers, not one step per answer as a session's belief is. The
powers come in two legs: first every annotator's user-model likelihood, as if
everyone were careful, then the mixture, bridged from that. Tempering the
mixture from the prior instead leaves the chains on its plateau, where every
annotator is "random" and no answer pulls ``w`` anywhere: with many close pairs
(a mutual-information session's) whole fits stayed there. An
annotator's *reliability* is the posterior probability that they are careful
(Rao-Blackwellised: the mean over the samples of that probability given the
sample); their *lapse* is the posterior share of their answers that are random
clicks. A random annotator's answers thus hardly move ``w``, and a careful one
counts fully.

What pooling cannot give: a feature the candidates barely cross (say one
candidate, a few metres of it, on a path that loses every comparison) is left
to the prior however many answers are pooled, as it is in each annotator's
own session. The weights to plan with take such a feature at an upper
credible bound (:func:`~backend.learning.config.plan_costs`, the session's
rule), so its weight is the prior's, not the study's, and moves with the seed
more than the weights the answers pin.

Everything is deterministic from (features, answers, configuration, seed).
Response times are not used here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray
from scipy.special import gammaln

from backend.learning.belief import (
    _EQUAL_SHARPNESS,
    _MIN_COST,
    LOG_BETA_PRIOR_SD,
    LOG_DELTA_PRIOR_SD,
    TARGET_ACCEPTANCE,
)
from backend.learning.config import LearnerConfig
from backend.learning.kernels import COMPILED_ROWS as _COMPILED_ROWS
from backend.learning.kernels import differences, equal_rows
from backend.learning.kernels import strict_rows as _strict_rows
from backend.learning.query import Answer

CHOICE_NAMES: tuple[str, ...] = ("a", "b", "equal")
"""The code of an answer's choice: 0 = A preferred, 1 = B preferred, 2 = about equal."""
PRIOR_CAREFUL = 0.8
"""A priori probability that an annotator answers by the user model rather than at random."""
CAREFUL_LOG_BETA_SD = 0.5
"""Spread (log units) of a careful annotator's rationality around the configuration's beta:
from about beta / e to beta * e (k = 10 to 50 on a person's scale of 20); an annotator whose
answers need a rationality far below that is better explained as answering at random."""
_SIGMA_RANGE = (1e-3, 5.0)
_ADAPT_EVERY = 10
_MAX_STAGES = 40
"""Most powers of the likelihood in the annealed start (the last goes straight to 1)."""
_SHRINKAGE = 0.1


_LN2 = 0.6931471805599453
"""numpy's ``NPY_LOGE2``: ``logaddexp(a, a) = a + ln 2``."""


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _scales(
    log_beta: NDArray[np.float64],
    log_delta: NDArray[np.float64],
    infer_delta: bool,
    delta: float,
    weak: bool,
    beta: NDArray[np.float64],
    m: NDArray[np.float64],
    sharp: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """:meth:`SamplingBelief.relative_scales` of (C, J) log rationalities and margins (the
    margin ``delta`` where it is not inferred) into (J, C) ``beta``, ``m`` and ``sharp``."""
    c, j_n = log_beta.shape
    for j in range(j_n):
        for i in range(c):
            beta[j, i] = math.exp(log_beta[i, j])
            mm = math.exp(log_delta[i, j]) if infer_delta else delta
            m[j, i] = mm
            sharp[j, i] = _EQUAL_SHARPNESS / mm if weak else 0.0


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _mixture(
    ll: NDArray[np.float64],
    log_careful: float,
    log_random: NDArray[np.float64],
    mix: float,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """:meth:`_Chains.combine` of (C, J) ``ll`` at ``mix`` in (0, 1] into ``out``: numpy's
    ``logaddexp(log_careful + ll, log_random)`` (its own formula), bridged from ``ll``."""
    c, j_n = ll.shape
    for i in range(c):
        for j in range(j_n):
            a = log_careful + ll[i, j]
            b = log_random[j]
            if a == b:
                v = a + _LN2
            else:
                d = a - b
                if d > 0:
                    v = a + math.log1p(math.exp(-d))
                elif d <= 0:
                    v = b + math.log1p(math.exp(d))
                else:
                    v = d  # NaN
            if mix < 1.0:
                v = (1.0 - mix) * ll[i, j] + mix * v
            out[i, j] = v


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _keep_moved(
    x: NDArray[np.float64],
    x_new: NDArray[np.float64],
    accept: NDArray[np.bool_],
    group: NDArray[np.intp],
) -> None:  # pragma: no cover - compiled
    """``x[k, i] = x_new[k, i]`` where chain ``i`` of row ``k``'s weight group ``group[k]``
    moved (``accept`` (C, G)): the margins of the moved chains, in place."""
    n, c = x.shape
    for k in range(n):
        g = group[k]
        for i in range(c):
            if accept[i, g]:
                x[k, i] = x_new[k, i]


@dataclass(frozen=True)
class SamplerSchedule:
    """How long the pooled sampler runs: ``chains`` chains, an annealed start of
    ``moves`` iterations per power of the likelihood, ``burn_in`` adapting iterations,
    then ``draws`` recorded states ``thin`` iterations apart each.

    The default's draws are many and its moves per power few: the weights to plan with take
    a tail quantile of the samples, which 480 of them (4 draws) left to the seed, and the
    powers need fewer moves than the 16 they had (``benchmarks/RESULTS.md``)."""

    chains: int = 120
    burn_in: int = 30
    draws: int = 12
    thin: int = 10
    moves: int = 8

    @property
    def n_samples(self) -> int:
        return self.chains * self.draws


DEFAULT_SCHEDULE = SamplerSchedule()
INDIVIDUAL_SCHEDULE = SamplerSchedule(chains=64, burn_in=30, draws=4, thin=10, moves=15)
"""An annotator's own posterior: fewer answers, fewer chains suffice."""


@dataclass(frozen=True)
class AnnotatorAnswers:
    """One annotator's answers in a study."""

    name: str
    """The annotator (unique within the study)."""
    pairs: NDArray[np.int64]
    """(n, 2) candidate indices (a, b) into the study's shared set, as shown (A, B)."""
    choices: NDArray[np.int64]
    """(n,) 0 = a preferred, 1 = b preferred, 2 = "about equal" (skips left out)."""

    def __post_init__(self) -> None:
        pairs = np.asarray(self.pairs, np.int64).reshape(-1, 2)
        choices = np.asarray(self.choices, np.int64).reshape(-1)
        if pairs.shape[0] != choices.shape[0]:
            raise ValueError(
                f"Annotator {self.name!r} has {pairs.shape[0]} pairs but {choices.shape[0]} choices."
            )
        if choices.size and (choices.min() < 0 or choices.max() > 2):
            raise ValueError(
                f"Annotator {self.name!r}: a choice is 0 (a), 1 (b) or 2 (equal); "
                f"got {sorted(set(choices.tolist()))}."
            )
        object.__setattr__(self, "pairs", pairs)
        object.__setattr__(self, "choices", choices)

    @property
    def n(self) -> int:
        """How many answers."""
        return int(self.choices.shape[0])

    def answers(self) -> list[Answer]:
        """The answers as the belief takes them: ``(i, j, "a" | "b" | "equal")``."""
        return [
            Answer(int(i), int(j), CHOICE_NAMES[int(c)])
            for (i, j), c in zip(self.pairs, self.choices, strict=True)
        ]

    @classmethod
    def of(cls, name: str, answers: Sequence[tuple[int, int, str | int]]) -> AnnotatorAnswers:
        """From ``(a, b, choice)`` tuples, choice a name ("a", "b", "equal"; "skip" is dropped) or a code."""
        kept = [(a, b, c) for a, b, c in answers if c != "skip"]
        codes = [CHOICE_NAMES.index(c) if isinstance(c, str) else int(c) for _, _, c in kept]
        pairs = np.array([(a, b) for a, b, _ in kept], np.int64).reshape(-1, 2)
        return cls(name, pairs, np.array(codes, np.int64))


@dataclass(frozen=True)
class PooledModel:
    """The weights a study's answers teach, and how far each annotator was trusted."""

    mean: NDArray[np.float64]
    """(d,) posterior mean weights, unit norm (the convention of ``SamplingBelief.mean``)."""
    std: NDArray[np.float64]
    """(d,) per-feature standard deviation of the posterior samples."""
    reliability: dict[str, float]
    """Per annotator, in [0, 1]: the posterior probability that they answer by the model, not at random."""
    rationality: dict[str, float]
    """Per annotator, the inferred rationality beta (posterior geometric mean)."""
    lapse: dict[str, float]
    """Per annotator, the inferred share of their answers that are random clicks."""
    individual: dict[str, NDArray[np.float64]]
    """Per annotator, the posterior mean weights of their own answers alone (unit norm)."""
    n_answers: int
    """Answers pooled (skips left out)."""
    uninformed_groups: tuple[int, ...]
    """Features no candidate varies: no answer informs them."""
    weights: NDArray[np.float64]
    """(d,) the weights to plan with: :meth:`LearnerConfig.weights` of the posterior on the
    study's candidates, the rule a session plans by (metres features:
    :func:`~backend.learning.config.plan_costs`)."""
    samples: NDArray[np.float64]
    """(M, d) the posterior samples of the weights, unit norm."""
    n_annotators: int = 0
    """Annotators pooled (those with at least one answer)."""


@dataclass(frozen=True)
class _Fit:
    """The sampler's result: samples of w and of each annotator's scalars."""

    samples: NDArray[np.float64]
    """(M, G, d) unit weights of each weight group (one for a pool, one per annotator alone)."""
    log_beta: NDArray[np.float64]
    """(M, J)."""
    careful: NDArray[np.float64]
    """(M, J) probability of "careful" given each sample (1 without the mixture)."""
    acceptance: float
    stages: int = 0
    """Powers of the likelihood the annealed start went through."""


def _unit_mean(samples: NDArray[np.float64]) -> NDArray[np.float64]:
    """The normalised mean of unit samples, or their principal axis when they cancel
    (as :attr:`SamplingBelief.mean` has it)."""
    m = samples.mean(axis=0)
    norm = float(np.linalg.norm(m))
    if norm > 1e-12:
        return m / norm
    _, vectors = np.linalg.eigh(samples.T @ samples)
    axis = vectors[:, -1]
    return axis if axis[np.argmax(np.abs(axis))] > 0 else -axis


class _Posterior:
    """The belief's own likelihood, answer by answer, for many annotators at once.

    A :class:`SamplingBelief` of the configuration supplies the subspace the
    weights live in, the prior over them, the margins of each answer and the
    log-likelihood of margins; its log-likelihood sums independent answers, so
    a margin given as its own column is one answer's log-probability (the
    scalar priors it adds are taken off again).

    With ``shared`` every annotator's answers speak of one ``w`` (the pool);
    without, each annotator has a ``w`` of their own (their own posteriors, all
    sampled side by side in one run).
    """

    def __init__(
        self,
        features: NDArray[np.float64],
        annotators: Sequence[AnnotatorAnswers],
        config: LearnerConfig,
        *,
        seed: int,
        mode: str | None,
        infer_beta: bool,
        careful_prior: bool = False,
        shared: bool = True,
    ) -> None:
        um = replace(config.user_model, infer_beta=infer_beta, response_time=False)
        cfg = replace(config, user_model=um)
        self.belief = cfg.belief(features.shape[1], seed=seed, n_samples=1, mode=mode).update(
            features, []
        )
        b = self.belief
        self.basis: NDArray[np.float64] = b.basis
        self.relative = b.relative
        self._scratch: dict[tuple[int, ...], NDArray[np.float64]] = {}
        self.infer_beta = infer_beta
        self.beta_sd = CAREFUL_LOG_BETA_SD if careful_prior else LOG_BETA_PRIOR_SD
        self.infer_delta = b.infer_delta
        self.beta0 = b.user.beta
        self.delta0 = b.user.delta
        self.n_annotators = j_n = len(annotators)
        members = [list(range(j_n))] if shared else [[j] for j in range(j_n)]
        self.n_w = len(members)
        self.group_of = np.zeros(j_n, np.intp) if shared else np.arange(j_n)
        self.member = np.zeros((j_n, self.n_w))
        self.member[np.arange(j_n), self.group_of] = 1.0
        rows = features @ self.basis
        self.evidence = []
        strict_owner: list[int] = []
        equal_owner: list[int] = []
        for group in members:
            answers: list[Answer] = []
            for j in group:
                got = annotators[j].answers()
                answers += got
                strict_owner += [j for a in got if a.choice != "equal"]
                equal_owner += [j for a in got if a.choice == "equal"]
            self.evidence.append(b.evidence(rows, answers))
        if self.relative:
            # Every group's named candidates stacked, and each answer's rows in that stack:
            # the margins of all groups gathered in one pass (see margins).
            self._rows = [ev.rows for ev in self.evidence if ev.rows is not None]
            sizes = [rows_g.shape[0] for rows_g in self._rows]
            base = np.concatenate([[0], np.cumsum(sizes)]).astype(np.intp)
            self._n_named = int(base[-1])
            stack = lambda key: np.concatenate(  # noqa: E731
                [getattr(ev, key) + base[g] for g, ev in enumerate(self.evidence)]
                or [np.zeros(0, np.intp)]
            ).astype(np.intp)
            self._lose, self._win = stack("lose"), stack("win")
            self._eq_j, self._eq_i = stack("eq_j"), stack("eq_i")
            self._named = base
        self.strict_owner = np.array(strict_owner, np.intp)
        self.equal_owner = np.array(equal_owner, np.intp)
        self.strict_group = self.group_of[self.strict_owner]
        self.equal_group = self.group_of[self.equal_owner]
        self.strict_sum = np.zeros((self.strict_owner.size, j_n))
        self.strict_sum[np.arange(self.strict_owner.size), self.strict_owner] = 1.0
        self.equal_sum = np.zeros((self.equal_owner.size, j_n))
        self.equal_sum[np.arange(self.equal_owner.size), self.equal_owner] = 1.0
        # The random annotator: the sequence's Dirichlet-multinomial probability.
        k = len(b.user.outcomes)
        self.null = np.array(
            [
                gammaln(k)
                - gammaln(a.n + k)
                + sum(gammaln(np.sum(a.choices == c) + 1.0) for c in range(k))
                for a in annotators
            ]
        )

    def prior_points(self, rng: np.random.Generator, c: int) -> NDArray[np.float64]:
        """(c, G, r) chain points drawn from the prior, for each of the G weight groups."""
        return self.belief.draw_prior(rng, (c, self.n_w), self.basis.shape[1])

    def radial(self, v: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(C, G) prior log density of chain points (C, G, r) and their (C, G, r) directions."""
        c, g, r = v.shape
        prior, direction = self.belief.radial(v.reshape(c * g, r))
        return prior.reshape(c, g), direction.reshape(c, g, r)

    def margins(self, direction: NDArray[np.float64]) -> tuple[Any, Any]:
        """(n_strict, C) and (n_equal, C) margins of every answer at each chain's direction.

        For the relative model: :meth:`SamplingBelief.margins`' numbers, each group's
        log costs stacked and every answer's difference gathered in one pass, into
        buffers kept from call to call (valid until the next call)."""
        if self.relative:
            c = direction.shape[0]
            buf = self._scratch.get((c, -1))
            if buf is None:
                n_s, n_e = self._lose.size, self._eq_j.size
                buf = self._scratch[(c, -1)] = np.empty((self._n_named + n_s + n_e, c))
            log_cost = buf[: self._n_named]
            x = buf[self._n_named : self._n_named + self._lose.size]
            y = buf[self._n_named + self._lose.size :]
            for g, rows_g in enumerate(self._rows):
                z = np.ascontiguousarray(direction[:, g])
                part = log_cost[self._named[g] : self._named[g + 1]]
                np.log(np.maximum(-(rows_g @ z.T), _MIN_COST, out=part), out=part)
            differences(log_cost, self._lose, self._win, x)
            differences(log_cost, self._eq_j, self._eq_i, y)
            return x, y
        xs, ys = [], []
        for g, ev in enumerate(self.evidence):
            x, y = self.belief.margins(np.ascontiguousarray(direction[:, g]), ev)
            xs.append(x if self.relative else x.T)
            ys.append(y if self.relative else y.T)
        return np.concatenate(xs), np.concatenate(ys)

    def per_annotator(
        self,
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        log_beta: NDArray[np.float64],
        log_delta: NDArray[np.float64] | None,
    ) -> NDArray[np.float64]:
        """(C, J) each annotator's log-likelihood at each chain's (w, beta_j, delta_j)."""
        if self.relative:
            return self._per_annotator_relative(x, y, log_beta, log_delta)
        b = self.belief
        c = log_beta.shape[0]
        lb_t = log_beta.T
        ld_t = None if log_delta is None else log_delta.T
        out = np.zeros((self.n_annotators, c))
        for margins, owner, summer, strict in (
            (x, self.strict_owner, self.strict_sum, True),
            (y, self.equal_owner, self.equal_sum, False),
        ):
            n = owner.size
            if n == 0:
                continue
            # Every (answer, chain) its own row of a single column, as the thesis model reads
            # one answer per row (the relative model has its own path above).
            flat = margins.reshape(n * c, 1)
            empty = np.zeros((n * c, 0))
            lb = lb_t[owner].reshape(-1)
            ld = None if ld_t is None else ld_t[owner].reshape(-1)
            sx, sy = (flat, empty) if strict else (empty, flat)
            ll = np.asarray(b.answer_loglik(sx, sy, lb, ld)).reshape(n, c)
            out += summer.T @ ll
        return out.T

    def _per_annotator_relative(
        self,
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        log_beta: NDArray[np.float64],
        log_delta: NDArray[np.float64] | None,
    ) -> NDArray[np.float64]:
        """:meth:`per_annotator` of the relative model, answer by answer as the belief's
        :meth:`~SamplingBelief.strict_log_p` and :meth:`~SamplingBelief.equal_log_p` have it.

        Each annotator's rationality and margin are exponentiated once per chain, not once
        per answer, and taken to their answers' rows; the (answers, chains) temporaries are
        kept from call to call (the sampler's most frequent call: a new array of that size
        is mostly page faults)."""
        b = self.belief
        c = log_beta.shape[0]
        out = np.zeros((self.n_annotators, c))
        if b.lapse > 0 and _COMPILED_ROWS:
            # The compiled rows (the same numbers): each annotator's scales read in place.
            scales = self._scratch.get((c, -2))
            if scales is None:
                scales = self._scratch[(c, -2)] = np.empty((3, self.n_annotators, c))
            beta, full_m, full_s = scales
            _scales(
                log_beta,
                log_beta if log_delta is None else log_delta,
                log_delta is not None,
                b.user.delta,
                b.user.weak,
                beta,
                full_m,
                full_s,
            )
            for margins, owner, summer, strict in (
                (x, self.strict_owner, self.strict_sum, True),
                (y, self.equal_owner, self.equal_sum, False),
            ):
                n = owner.size
                if n == 0:
                    continue
                ll = self._scratch.get((n, c, strict))
                if ll is None:
                    ll = self._scratch[(n, c, strict)] = np.empty((n, c))
                if strict:
                    _strict_rows(margins, owner, beta, full_m, full_s, b.lapse, b.user.weak, ll)
                else:
                    equal_rows(margins, owner, full_m, full_s, b.equal_lapse_log, ll)
                out += summer.T @ ll
            return out.T
        beta, m, sharp = b.relative_scales(
            np.ascontiguousarray(log_beta.T),
            None if log_delta is None else np.ascontiguousarray(log_delta.T),
        )
        for margins, owner, summer, strict in (
            (x, self.strict_owner, self.strict_sum, True),
            (y, self.equal_owner, self.equal_sum, False),
        ):
            n = owner.size
            if n == 0:
                continue
            buf = self._scratch.get((n, c, strict, 5))
            if buf is None:
                buf = self._scratch[(n, c, strict, 5)] = np.empty((5, n, c))
            rows_m = m if np.ndim(m) == 0 else np.take(m, owner, axis=0, out=buf[1])
            rows_s = sharp if np.ndim(sharp) == 0 else np.take(sharp, owner, axis=0, out=buf[2])
            if strict:
                rows_b = np.take(beta, owner, axis=0, out=buf[0])
                ll = b.strict_log_p(margins, rows_b, rows_m, rows_s, out=buf[3], scratch=buf[4])
            else:
                ll = b.equal_log_p(margins, rows_m, rows_s)
                if b.lapse > 0:
                    ll += b.equal_lapse_log
            out += summer.T @ ll
        return out.T

    def scalar_prior(
        self, log_beta: NDArray[np.float64], log_delta: NDArray[np.float64] | None
    ) -> NDArray[np.float64]:
        """(C, J) log prior density of each annotator's inferred rationality and margin."""
        out = np.zeros(log_beta.shape)
        if self.infer_beta:
            out -= 0.5 * ((log_beta - math.log(self.beta0)) / self.beta_sd) ** 2
        if log_delta is not None:
            out -= 0.5 * ((log_delta - math.log(self.delta0)) / LOG_DELTA_PRIOR_SD) ** 2
        return out

    def weights(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """(..., d) unit weights of chain points ``v`` (..., r)."""
        return self.belief.direction(v) @ self.basis.T


def _shapes(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """(G, r, r) Cholesky factors of each weight group's chain covariance, shrunk to isotropy."""
    c, g_n, r = v.shape
    out = np.empty((g_n, r, r))
    for g in range(g_n):
        if c <= r:
            out[g] = np.eye(r) / math.sqrt(r)
            continue
        cov = np.cov(v[:, g].T).reshape(r, r)
        iso = max(float(np.trace(cov)) / r, 1e-12)
        cov = (1.0 - _SHRINKAGE) * cov + _SHRINKAGE * iso * np.eye(r)
        out[g] = np.linalg.cholesky(cov + 1e-12 * np.eye(r))
    return out


def _tune(
    sigma: NDArray[np.float64], accepted: NDArray[np.float64], total: int
) -> NDArray[np.float64]:
    """Multiplicative tuning of step sizes towards the target acceptance (frozen after burn-in)."""
    rate = accepted / max(total, 1)
    return np.clip(sigma * np.exp(2.0 * (rate - TARGET_ACCEPTANCE)), *_SIGMA_RANGE)


def _resample(rng: np.random.Generator, log_w: NDArray[np.float64]) -> NDArray[np.intp]:
    """Systematic resampling of each column: (C, G) chain indices drawn in proportion to
    ``exp(log_w)`` (C, G)."""
    c, g_n = log_w.shape
    w = np.exp(log_w - log_w.max(axis=0))
    cum = np.cumsum(w / w.sum(axis=0), axis=0)
    cum[-1] = 1.0
    u = (rng.random(g_n) + np.arange(c)[:, None]) / c
    return np.stack([np.searchsorted(cum[:, g], u[:, g]) for g in range(g_n)], axis=1).astype(
        np.intp
    )


class _Chains:
    """The state of every chain: points, scalars, margins and likelihoods, moved together."""

    def __init__(
        self, post: _Posterior, rng: np.random.Generator, chains: int, mixture: bool
    ) -> None:
        self.post, self.rng, self.mixture = post, rng, mixture
        self.mix = 1.0
        c, j_n, g_n = chains, post.n_annotators, post.n_w
        self.v = post.prior_points(rng, c)
        log_beta = np.full((c, j_n), math.log(post.beta0))
        if post.infer_beta:
            log_beta = log_beta + post.beta_sd * rng.standard_normal((c, j_n))
        self.log_beta = log_beta
        self.log_delta: NDArray[np.float64] | None = None
        if post.infer_delta:
            self.log_delta = math.log(post.delta0) + LOG_DELTA_PRIOR_SD * rng.standard_normal(
                (c, j_n)
            )
        self.log_careful = math.log(PRIOR_CAREFUL)
        self.log_random = math.log1p(-PRIOR_CAREFUL) + post.null
        self.radial, direction = post.radial(self.v)
        x, y = post.margins(direction)
        self.x, self.y = x.copy(), y.copy()  # the state's own (margins' buffers are reused)
        self.ll = post.per_annotator(self.x, self.y, self.log_beta, self.log_delta)
        self.prior_s = post.scalar_prior(self.log_beta, self.log_delta)
        self.sigma = np.full(g_n, 0.5)
        self.sigma_s = np.full(j_n, 0.3)
        self.shapes = _shapes(self.v)
        self.acc_w = np.zeros(g_n)
        self.acc_s = np.zeros(j_n)
        self.moves = 0
        self._combined: tuple[float, NDArray[np.float64]] | None = None

    def combined(self) -> NDArray[np.float64]:
        """:meth:`combine` of the state's :attr:`ll`, kept while the chains and :attr:`mix`
        stay (each step updates it where it moved the chains: combine is elementwise)."""
        if self._combined is None or self._combined[0] != self.mix:
            self._combined = (self.mix, self.combine(self.ll))
        return self._combined[1]

    def combine(self, ll: NDArray[np.float64]) -> NDArray[np.float64]:
        """(C, J) each annotator's likelihood with their class summed out, bridged from
        "everyone careful" by :attr:`mix` (0: the user model alone, 1: the mixture)."""
        if not self.mixture or self.mix <= 0.0:
            return ll
        if _COMPILED_ROWS:
            out = np.empty(ll.shape)
            _mixture(ll, self.log_careful, self.log_random, self.mix, out)
            return out
        mixed = np.logaddexp(self.log_careful + ll, self.log_random)
        return mixed if self.mix >= 1.0 else (1.0 - self.mix) * ll + self.mix * mixed

    def mixture_gain(self) -> NDArray[np.float64]:
        """(C, G) per weight group, the full mixture's log-likelihood less "everyone careful"'s."""
        if not self.mixture:
            return np.zeros((self.ll.shape[0], self.post.n_w))
        mixed = np.logaddexp(self.log_careful + self.ll, self.log_random)
        return (mixed - self.ll) @ self.post.member

    def group_loglik(self) -> NDArray[np.float64]:
        """(C, G) each weight group's log-likelihood at each chain."""
        return self.combined() @ self.post.member

    def careful(self) -> NDArray[np.float64]:
        """(C, J) the probability that each annotator is careful, given each chain's state."""
        if not self.mixture:
            return np.ones(self.ll.shape)
        gap = np.clip(self.log_random - self.log_careful - self.ll, -700.0, 700.0)
        return 1.0 / (1.0 + np.exp(gap))

    def resample(self, idx: NDArray[np.intp]) -> None:
        """Keep chain ``idx[c, g]`` of each weight group as its chain ``c``."""
        post = self.post
        take = np.take_along_axis
        self.v = take(self.v, idx[:, :, None], axis=0)
        self.radial = take(self.radial, idx, axis=0)
        by_annotator = idx[:, post.group_of]
        self.ll = take(self.ll, by_annotator, axis=0)
        self.prior_s = take(self.prior_s, by_annotator, axis=0)
        self.log_beta = take(self.log_beta, by_annotator, axis=0)
        if self.log_delta is not None:
            self.log_delta = take(self.log_delta, by_annotator, axis=0)
        self.x = take(self.x, idx.T[post.strict_group], axis=1)
        self.y = take(self.y, idx.T[post.equal_group], axis=1)
        self._combined = None

    def step(self, tau: float) -> None:
        """One Metropolis-within-Gibbs iteration at likelihood power ``tau``."""
        post, rng = self.post, self.rng
        c, j_n, g_n = self.ll.shape[0], post.n_annotators, post.n_w
        # w given the scalars, each weight group on its own.
        move = np.einsum("cgr,gsr->cgs", rng.standard_normal(self.v.shape), self.shapes)
        prop = self.v + self.sigma[None, :, None] * move
        radial_p, dir_p = post.radial(prop)
        x_p, y_p = post.margins(dir_p)
        ll_p = post.per_annotator(x_p, y_p, self.log_beta, self.log_delta)
        combined = self.combined()
        cur = self.radial + tau * (combined @ post.member)
        combined_p = self.combine(ll_p)
        new = radial_p + tau * (combined_p @ post.member)
        accept = np.log(rng.random((c, g_n))) < new - cur
        self.v = np.where(accept[:, :, None], prop, self.v)
        self.radial = np.where(accept, radial_p, self.radial)
        by_annotator = accept[:, post.group_of]
        self.ll = np.where(by_annotator, ll_p, self.ll)
        combined = np.where(by_annotator, combined_p, combined)
        self._combined = (self.mix, combined)
        _keep_moved(self.x, x_p, accept, post.strict_group)
        _keep_moved(self.y, y_p, accept, post.equal_group)
        self.acc_w += accept.sum(axis=0)
        self.moves += 1
        if not (post.infer_beta or self.log_delta is not None):
            return
        # Each annotator's scalars given w: independent, accepted one by one.
        lb_p = self.log_beta
        if post.infer_beta:
            lb_p = self.log_beta + self.sigma_s * rng.standard_normal((c, j_n))
        ld_p = None
        if self.log_delta is not None:
            ld_p = self.log_delta + self.sigma_s * rng.standard_normal((c, j_n))
        ll_s = post.per_annotator(self.x, self.y, lb_p, ld_p)
        prior_p = post.scalar_prior(lb_p, ld_p)
        combined_s = self.combine(ll_s)
        gain = tau * (combined_s - combined) + prior_p - self.prior_s
        ok = np.log(rng.random((c, j_n))) < gain
        self._combined = (self.mix, np.where(ok, combined_s, combined))
        self.log_beta = np.where(ok, lb_p, self.log_beta)
        if self.log_delta is not None and ld_p is not None:
            self.log_delta = np.where(ok, ld_p, self.log_delta)
        self.ll = np.where(ok, ll_s, self.ll)
        self.prior_s = np.where(ok, prior_p, self.prior_s)
        self.acc_s += ok.sum(axis=0)

    def adapt(self) -> None:
        """Tune the step sizes to the acceptance since the last call; reshape the proposals."""
        c = self.ll.shape[0]
        self.sigma = _tune(self.sigma, self.acc_w, self.moves * c)
        self.sigma_s = _tune(self.sigma_s, self.acc_s, self.moves * c)
        self.acc_w[:] = 0
        self.acc_s[:] = 0
        self.moves = 0
        self.shapes = _shapes(self.v)


def _next_power(loglik: NDArray[np.float64], tau: float) -> float:
    """The next power after ``tau`` of the (C, G) log-likelihood increment ``loglik``: the
    largest whose reweighting keeps an effective sample size of half the chains in every
    weight group (bisection), at most 1."""
    c = loglik.shape[0]

    def ess(step: float) -> float:
        log_w = step * loglik
        w = np.exp(log_w - log_w.max(axis=0))
        return float(np.min(w.sum(axis=0) ** 2 / (w**2).sum(axis=0)))

    room = 1.0 - tau
    if ess(room) >= 0.5 * c:
        return 1.0
    lo, hi = 0.0, room
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if ess(mid) >= 0.5 * c:
            lo = mid
        else:
            hi = mid
    return tau + max(lo, 1e-6 * room)


def _sample(
    post: _Posterior, rng: np.random.Generator, schedule: SamplerSchedule, mixture: bool
) -> _Fit:
    """Metropolis-within-Gibbs over (w, beta_j, delta_j) with each annotator's class summed out.

    The start is annealed (sequential Monte Carlo with Metropolis moves, Del
    Moral et al., JRSS B 2006): the likelihood comes in by powers ``tau``
    rising from 0 to 1, each step as large as keeps half the chains' worth of
    effective samples; at each step the chains are resampled by the increment's
    weight and moved ``schedule.moves`` times. So every chain finds the
    posterior's mode however far from the prior it is. With ``mixture`` the
    first leg takes every annotator as careful and a second one bridges to the
    mixture by powers ``mix`` of its gain over that (the target
    ``prior * L_careful^(1 - mix) * L_mixture^mix``), so the chains enter the
    mixture where the careful answers put ``w``. Then ``burn_in`` iterations at
    the posterior and the recorded ones.
    """
    chains = _Chains(post, rng, schedule.chains, mixture)
    # First leg: everyone careful (the user model alone), tau from 0 to 1.
    chains.mix = 0.0
    tau = 0.0
    stages = 0
    while tau < 1.0:
        loglik = chains.group_loglik()
        stages += 1
        new_tau = _next_power(loglik, tau) if stages < _MAX_STAGES else 1.0
        chains.resample(_resample(rng, (new_tau - tau) * loglik))
        tau = new_tau
        chains.adapt()
        for _m in range(schedule.moves):
            chains.step(tau)
    # Second leg: the mixture comes in by powers too, from where the careful answers put w.
    mix = 0.0 if mixture else 1.0
    while mix < 1.0:
        gain = chains.mixture_gain()
        stages += 1
        new_mix = _next_power(gain, mix) if stages < 2 * _MAX_STAGES else 1.0
        chains.resample(_resample(rng, (new_mix - mix) * gain))
        mix = chains.mix = new_mix
        chains.adapt()
        for _m in range(schedule.moves):
            chains.step(1.0)
    chains.mix = 1.0
    chains.adapt()
    for t in range(schedule.burn_in):
        chains.step(1.0)
        if (t + 1) % _ADAPT_EVERY == 0:
            chains.adapt()
    out_w, out_lb, out_care = [], [], []
    for t in range(schedule.draws * schedule.thin):
        chains.step(1.0)
        if (t + 1) % schedule.thin == 0:
            out_w.append(post.weights(chains.v))
            out_lb.append(chains.log_beta.copy())
            out_care.append(chains.careful())
    accepted = int(chains.acc_w.sum())
    return _Fit(
        samples=np.concatenate(out_w),
        log_beta=np.concatenate(out_lb),
        careful=np.concatenate(out_care),
        acceptance=accepted
        / max(schedule.draws * schedule.thin * chains.ll.shape[0] * post.n_w, 1),
        stages=stages,
    )


def _check(features: Any, annotators: Sequence[AnnotatorAnswers]) -> NDArray[np.float64]:
    phi = np.asarray(features, np.float64)
    if phi.ndim != 2 or phi.shape[0] < 2:
        raise ValueError(f"features must be a (K >= 2, d) array; got shape {phi.shape}.")
    if not np.all(np.isfinite(phi)):
        raise ValueError("features must be finite numbers.")
    names = [a.name for a in annotators]
    if len(set(names)) != len(names):
        raise ValueError("Each annotator of a study needs a name of their own.")
    k = phi.shape[0]
    for a in annotators:
        if a.n and (a.pairs.min() < 0 or a.pairs.max() >= k):
            raise ValueError(
                f"Annotator {a.name!r} names a candidate outside the study's {k} (0..{k - 1})."
            )
        if a.n and np.any(a.pairs[:, 0] == a.pairs[:, 1]):
            raise ValueError(f"Annotator {a.name!r} compares a candidate with itself.")
    return phi


class _Samples:
    """Samples, mean and the candidates' features, as :meth:`LearnerConfig.weights` reads a
    belief (so the pool plans by the rule a session plans by)."""

    def __init__(self, samples: NDArray[np.float64], features: NDArray[np.float64]) -> None:
        self.samples = samples
        self.mean = _unit_mean(samples)
        self.features = features


def _individual(
    phi: NDArray[np.float64],
    annotators: Sequence[AnnotatorAnswers],
    config: LearnerConfig,
    seed: int,
    mode: str | None,
    schedule: SamplerSchedule,
) -> dict[str, NDArray[np.float64]]:
    """Each annotator's own posterior mean under the configuration's learner (all in one run)."""
    if not annotators:
        return {}
    post = _Posterior(
        phi,
        annotators,
        config,
        seed=seed,
        mode=mode,
        infer_beta=config.user_model.infer_beta,
        shared=False,
    )
    n = sum(a.n for a in annotators)
    fit = _sample(post, _rng(seed, n, 1), schedule, mixture=False)
    return {a.name: _unit_mean(fit.samples[:, k]) for k, a in enumerate(annotators)}


def _rng(seed: int, n_answers: int, *tags: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(n_answers), *tags])


def _model(
    phi: NDArray[np.float64],
    annotators: Sequence[AnnotatorAnswers],
    config: LearnerConfig,
    fit: _Fit,
    post: _Posterior,
    individual: dict[str, NDArray[np.float64]],
    lapse_of_model: float,
) -> PooledModel:
    samples = fit.samples[:, 0]
    samples.setflags(write=False)
    careful = fit.careful.mean(axis=0)
    beta = np.exp(fit.log_beta.mean(axis=0))
    names = [a.name for a in annotators]
    return PooledModel(
        mean=_unit_mean(samples),
        std=samples.std(axis=0),
        reliability={n: float(careful[k]) for k, n in enumerate(names)},
        rationality={n: float(beta[k]) for k, n in enumerate(names)},
        lapse={
            n: float((1.0 - careful[k]) + careful[k] * lapse_of_model) for k, n in enumerate(names)
        },
        individual=individual,
        n_answers=int(sum(a.n for a in annotators)),
        uninformed_groups=post.belief.uninformed_groups,
        weights=np.asarray(config.weights(_Samples(samples, phi)), np.float64),
        samples=samples,
        n_annotators=sum(a.n > 0 for a in annotators),
    )


def fit_pooled(
    features: Any,
    annotators: Sequence[AnnotatorAnswers],
    config: LearnerConfig,
    *,
    seed: int = 0,
    mode: str | None = None,
    schedule: SamplerSchedule = DEFAULT_SCHEDULE,
    individual: bool = True,
) -> PooledModel:
    """The pooled model of a study's answers: one ``w``, a rationality and a class per annotator.

    Parameters
    ----------
    features
        (K, d) the study's shared candidates' features, as
        :func:`~backend.learning.candidates.learner_candidates`
        (or a session of ``config``) computes them.
    annotators
        Every annotator's answers (an annotator without answers is reported with
        the prior's reliability and does not move the weights).
    config
        The learner: features' kind, user model (its ``beta`` centres every
        annotator's rationality prior, its lapse is a careful annotator's).
    seed
        Seeds every random number of the fit.
    mode
        "traversability" or "concealment" (concealment ties the hidden features'
        costs a priori, as a session's belief does).
    individual
        Also fit each annotator's own posterior (:attr:`PooledModel.individual`;
        empty otherwise).

    Examples
    --------
    >>> phi = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]])
    >>> a = AnnotatorAnswers("ann", np.array([[0, 1]] * 6), np.zeros(6, np.int64))
    >>> m = fit_pooled(phi, [a], LearnerConfig.thesis())
    >>> bool(m.mean[0] > m.mean[1]), m.n_answers
    (True, 6)
    """
    phi = _check(features, annotators)
    post = _Posterior(
        phi, annotators, config, seed=seed, mode=mode, infer_beta=True, careful_prior=True
    )
    n = sum(a.n for a in annotators)
    fit = _sample(post, _rng(seed, n, 0), schedule, mixture=True)
    ind = (
        _individual(phi, annotators, config, seed, mode, INDIVIDUAL_SCHEDULE) if individual else {}
    )
    return _model(phi, annotators, config, fit, post, ind, config.user_model.lapse)


def fit_naive(
    features: Any,
    annotators: Sequence[AnnotatorAnswers],
    config: LearnerConfig,
    *,
    seed: int = 0,
    mode: str | None = None,
    schedule: SamplerSchedule = DEFAULT_SCHEDULE,
    individual: bool = True,
) -> PooledModel:
    """Every answer in one belief with one rationality, trusting every annotator alike.

    The baseline :func:`fit_pooled` is measured against: the configuration's
    learner over all the answers as if one annotator gave them. Reliability is 1
    for everyone; rationality and lapse are the one belief's.
    """
    phi = _check(features, annotators)
    merged = AnnotatorAnswers(
        "all",
        np.concatenate([a.pairs for a in annotators]).reshape(-1, 2)
        if annotators
        else np.zeros((0, 2), np.int64),
        np.concatenate([a.choices for a in annotators]) if annotators else np.zeros(0, np.int64),
    )
    post = _Posterior(
        phi, [merged], config, seed=seed, mode=mode, infer_beta=config.user_model.infer_beta
    )
    fit = _sample(post, _rng(seed, merged.n, 2), schedule, mixture=False)
    ind = (
        _individual(phi, annotators, config, seed, mode, INDIVIDUAL_SCHEDULE) if individual else {}
    )
    beta = float(np.exp(fit.log_beta.mean()))
    samples = fit.samples[:, 0]
    samples.setflags(write=False)
    names = [a.name for a in annotators]
    return PooledModel(
        mean=_unit_mean(samples),
        std=samples.std(axis=0),
        reliability={n: 1.0 for n in names},
        rationality={n: beta for n in names},
        lapse={n: config.user_model.lapse for n in names},
        individual=ind,
        n_answers=merged.n,
        uninformed_groups=post.belief.uninformed_groups,
        weights=np.asarray(config.weights(_Samples(samples, phi)), np.float64),
        samples=samples,
        n_annotators=sum(a.n > 0 for a in annotators),
    )


def pooled_curve(
    features: Any,
    answers_in_time_order: Sequence[tuple[str, int, int, int]],
    config: LearnerConfig,
    *,
    seed: int = 0,
    every: int = 1,
    mode: str | None = None,
    schedule: SamplerSchedule = DEFAULT_SCHEDULE,
) -> list[PooledModel]:
    """The pooled model after every ``every`` answers (and after the last), oldest first.

    ``answers_in_time_order`` holds ``(annotator, a, b, choice)`` in the order
    the answers were given (choice coded as in :class:`AnnotatorAnswers`; the annotators
    in the order of their first answer). Each
    point is :func:`fit_pooled` of the answers so far (without the individual
    fits), so the curve's last point is the study's pooled model.
    """
    every = int(every)
    if every < 1:
        raise ValueError(f"every must be at least 1; got {every}.")
    rows = list(answers_in_time_order)
    order: list[str] = []
    for name, *_ in rows:
        if name not in order:
            order.append(name)
    ends = list(range(every, len(rows) + 1, every))
    if rows and (not ends or ends[-1] != len(rows)):
        ends.append(len(rows))
    out = []
    for end in ends:
        upto = rows[:end]
        groups = [
            AnnotatorAnswers.of(name, [(a, b, c) for n, a, b, c in upto if n == name])
            for name in order
        ]
        groups = [g for g in groups if g.n]
        out.append(
            fit_pooled(
                features, groups, config, seed=seed, mode=mode, schedule=schedule, individual=False
            )
        )
    return out
