"""One typed, validated description of a learner: features, user model, acquisition, batch.

The vocabularies are ``typing.Literal`` aliases (:data:`~backend.planning.features.FeatureKind`,
:data:`~backend.learning.acquisition.Acquisition`, :data:`~backend.learning.optimizer.BatchMethod`),
so a schema can take their values with ``typing.get_args``.

:class:`LearnerConfig` is what a session (or a simulation, the evaluation, a
benchmark) needs to rebuild its learner from the answers: which features the
candidates carry (:mod:`backend.planning.features`), which annotator model the
belief assumes (:class:`UserModelConfig`), which acquisition picks the pairs
and whether pairs are asked in batches. It is stored as JSON
(:meth:`LearnerConfig.to_dict`) and rebuilt from it
(:meth:`LearnerConfig.from_dict`, which names every bad value in a sentence).

:meth:`LearnerConfig.default` is the best measured configuration (see
``benchmarks/RESULTS.md``, "person-like annotator"); :meth:`LearnerConfig.thesis`
is the thesis's learner, which the services use today.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.learning.acquisition import ACQUISITIONS, Acquisition
from backend.learning.belief import SamplingBelief
from backend.learning.optimizer import BATCH_METHODS, BatchMethod
from backend.learning.user_model import DEFAULT_BETA, DEFAULT_DELTA
from backend.planning.costs import MAX_COST_RATIO
from backend.planning.features import FEATURE_KINDS, FeatureKind, n_features

RELATIVE_BETA = 20.0
"""Prior centre of the rationality on the relative scale: a 5 % cheaper path is chosen
with odds e^1 (73 %), a 15 % cheaper one 95 % of the time."""


PRIOR_MAX_RATIO = 2.0 * MAX_COST_RATIO
"""Metres features: a priori no metre costs more than this many times another: twice what a
costmap holds (:data:`~backend.planning.costs.MAX_COST_RATIO`, 3), so that a person's dearest
terrain, at or past the costmap's cap, is well inside the prior."""
CONCEALMENT_PRIOR_MAX_RATIO = 5.0 * MAX_COST_RATIO
"""Metres features in concealment: the bound of :data:`PRIOR_MAX_RATIO` there. A person
weighs a metre in the adversary's sight against hidden ones, and puts it far dearer than one
terrain against another: ten hidden metres, say (the simulated person's,
:data:`~backend.evaluation.people.PERSON_CONCEALMENT_COSTS`), past traversability's 6. A
prior that cannot say 10 explains such answers by making some hidden ways dear instead;
at 15 it is well inside."""
HIDDEN_CORRELATION = 0.8
"""Concealment: prior correlation of the costs of the ways of being hidden (by each group, by relief)."""
PLAN_QUANTILE = 0.9
"""Metres features: a feature the best path shown does not cross is planned at this
posterior quantile of its cost (an upper credible bound; see :func:`plan_costs`)."""
RELATIVE_MARGIN = 0.02
"""Prior centre of the "about equal" margin on the relative scale: 2 % apart looks the same."""


def _known_settings(data: Any, cls: type, what: str) -> dict[str, Any]:
    """``data`` as a dict of ``cls``'s fields, or a ``ValueError`` naming what is wrong."""
    if not isinstance(data, dict):
        raise ValueError(f"The {what} settings are a JSON object; got {type(data).__name__}.")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(
            f"Unknown {what} setting(s) {', '.join(map(str, unknown))}; the settings are "
            f"{', '.join(sorted(known))}."
        )
    return dict(data)


@dataclass(frozen=True)
class UserModelConfig:
    """The annotator model of the belief (:class:`~backend.learning.belief.SamplingBelief`)."""

    beta: float = RELATIVE_BETA
    """Rationality, or the centre of its prior when inferred."""
    infer_beta: bool = True
    """Sample the rationality per session."""
    lapse: float = 0.1
    """Probability that an answer is a random click."""
    equal_margin: float = RELATIVE_MARGIN
    """The "about equal" margin, or the centre of its prior; 0 = no "equal". With metres
    features a relative cost difference (0.02: within 2 % looks the same); with thesis
    features Biyik's delta in log-odds units."""
    infer_margin: bool = True
    """Sample the margin per session (from how often the person says "equal")."""
    response_time: bool = False
    """Use each answer's response time as evidence of how clear the preference was."""

    def __post_init__(self) -> None:
        for name in ("infer_beta", "infer_margin", "response_time"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(
                    f"user_model.{name} must be true or false; got {getattr(self, name)!r}."
                )
        for name in ("beta", "lapse", "equal_margin"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"user_model.{name} must be a number; got {value!r}.")
            if not math.isfinite(value):
                raise ValueError(f"user_model.{name} must be a finite number; got {value!r}.")
            object.__setattr__(self, name, float(value))
        if self.beta <= 0:
            raise ValueError(f"user_model.beta must be positive; got {self.beta:g}.")
        if not 0 <= self.lapse < 1:
            raise ValueError(f"user_model.lapse must be in [0, 1); got {self.lapse:g}.")
        if self.equal_margin < 0:
            raise ValueError(f"user_model.equal_margin must be >= 0; got {self.equal_margin:g}.")
        if self.infer_margin and self.equal_margin == 0:
            raise ValueError(
                "user_model.infer_margin needs a positive equal_margin to centre its prior on."
            )


@dataclass(frozen=True)
class LearnerConfig:
    """How a labelling session learns; JSON-able with :meth:`to_dict` / :meth:`from_dict`.

    Examples
    --------
    >>> c = LearnerConfig.default()
    >>> LearnerConfig.from_dict(c.to_dict()) == c
    True
    >>> LearnerConfig.thesis().features
    'thesis'
    """

    features: FeatureKind = "metres"
    """Candidates' features: "thesis" (mean shares) or "metres" (path integrals)."""
    user_model: UserModelConfig = field(default_factory=UserModelConfig)
    acquisition: Acquisition = "easy_information"
    batch: BatchMethod | None = None
    """None asks one pair at a time; otherwise how a batch is chosen."""
    batch_size: int = 1
    cover_groups: bool = True
    """Make the candidates cross every group the map allows (and report the rest)."""
    ratio_prior: bool = True
    """Metres features: a priori no metre costs more than a few times another
    (:func:`prior_max_ratio`: 6 times, 15 in concealment)."""

    def __post_init__(self) -> None:
        if self.features not in FEATURE_KINDS:
            raise ValueError(
                f"features must be one of {', '.join(FEATURE_KINDS)}; got {self.features!r}."
            )
        if not isinstance(self.user_model, UserModelConfig):
            raise ValueError("user_model must be a UserModelConfig.")
        if self.acquisition not in ACQUISITIONS:
            raise ValueError(
                f"acquisition must be one of {', '.join(ACQUISITIONS)}; got {self.acquisition!r}."
            )
        if self.batch is not None and self.batch not in BATCH_METHODS:
            raise ValueError(
                f"batch must be null or one of {', '.join(BATCH_METHODS)}; got {self.batch!r}."
            )
        if isinstance(self.batch_size, bool) or not isinstance(self.batch_size, int):
            raise ValueError(f"batch_size must be a whole number; got {self.batch_size!r}.")
        if self.batch_size < 1 or (self.batch is None and self.batch_size != 1):
            raise ValueError(
                f"batch_size must be 1 without a batch method, and at least 1 with one; "
                f"got {self.batch_size}."
            )
        if not isinstance(self.ratio_prior, bool):
            raise ValueError(f"ratio_prior must be true or false; got {self.ratio_prior!r}.")
        if not isinstance(self.cover_groups, bool):
            raise ValueError(f"cover_groups must be true or false; got {self.cover_groups!r}.")
        if self.features == "thesis" and self.user_model.response_time:
            raise ValueError("user_model.response_time needs metres features.")

    # ------------------------------------------------------------------ presets
    @classmethod
    def default(cls) -> LearnerConfig:
        """The best measured learner (metres features, robust model, easy questions)."""
        return cls()

    @classmethod
    def thesis(cls) -> LearnerConfig:
        """The thesis's learner, as the services run it today."""
        return cls(
            features="thesis",
            user_model=UserModelConfig(
                beta=DEFAULT_BETA,
                infer_beta=False,
                lapse=0.0,
                equal_margin=DEFAULT_DELTA,
                infer_margin=False,
            ),
            acquisition="mutual_information",
            cover_groups=False,
            ratio_prior=False,
        )

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data: ``{"features": ..., "user_model": {...}, "acquisition": ..., ...}``."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Any) -> LearnerConfig:
        """Rebuild from :meth:`to_dict`'s form; missing keys take :meth:`default`'s values.

        Raises
        ------
        ValueError
            For an unknown key or a bad value, in a sentence naming it.
        """
        values = _known_settings(data, cls, "learner")
        um = values.get("user_model", {})
        if not isinstance(um, UserModelConfig):
            settings = _known_settings(um, UserModelConfig, "user_model")
            values["user_model"] = UserModelConfig(**settings)
        return cls(**values)

    # ------------------------------------------------------------------ what it builds
    @property
    def relative(self) -> bool:
        """Whether the belief uses the relative (log cost ratio) model: with metres features."""
        return self.features == "metres"

    def n_features(self, world: Any, mode: str) -> int:
        """How many features a candidate of ``world`` carries in ``mode``."""
        return n_features(world, mode, self.features)

    def belief(
        self, n_features: int, seed: int = 0, n_samples: int = 1000, mode: str | None = None
    ) -> SamplingBelief:
        """A fresh :class:`~backend.learning.belief.SamplingBelief` of this configuration.

        ``mode`` ("concealment") ties the costs of every hidden feature a priori
        (metres features: the groups' and the relief's, not the exposed one).
        Metres features take the adaptive sampler schedule
        (:func:`~backend.learning.belief.sampler_schedule`): a short run where an answer
        moves the posterior little, some 2.5 times fewer iterations over a session, with
        the posterior as close to a long run's as the fixed schedule's from the tenth answer
        on (``benchmarks/RESULTS.md``).
        """
        um = self.user_model
        blocks = None
        if self.relative and mode == "concealment":
            blocks = [0] * (n_features - 1) + [1]
        return SamplingBelief(
            n_features,
            seed=seed,
            n_samples=n_samples,
            beta=um.beta,
            delta=um.equal_margin,
            infer_beta=um.infer_beta,
            relative=self.relative,
            lapse=um.lapse,
            infer_delta=um.infer_margin,
            max_ratio=prior_max_ratio(mode) if self.relative and self.ratio_prior else None,
            prior_blocks=blocks,
            prior_correlation=HIDDEN_CORRELATION if blocks is not None else 0.0,
            response_time=um.response_time,
            schedule="adaptive" if self.relative else "fixed",
        )

    def weights(self, belief: Any) -> NDArray[np.float64]:
        """The weights to plan with, from a belief of this configuration.

        Thesis features: the posterior mean (unit norm), as the services use it.
        Metres features: minus :func:`plan_costs` of the belief's samples on its
        candidates (the cheapest 1), which
        :func:`~backend.planning.costs.ratio_costs` then maps onto a costmap.
        """
        if not self.relative:
            return np.asarray(belief.mean, np.float64)
        samples = np.asarray(belief.samples, np.float64)
        # Without the candidates (no update yet, or bare samples) every feature is the
        # incumbent's: the posterior medians.
        phi = getattr(belief, "features", None)
        return -plan_costs(samples, np.ones((1, samples.shape[1])) if phi is None else phi)


def prior_max_ratio(mode: str | None) -> float:
    """The ratio prior's bound for metres features in ``mode``: :data:`PRIOR_MAX_RATIO`, or
    :data:`CONCEALMENT_PRIOR_MAX_RATIO` in concealment.

    Examples
    --------
    >>> prior_max_ratio("traversability"), prior_max_ratio("concealment")
    (6.0, 15.0)
    """
    return CONCEALMENT_PRIOR_MAX_RATIO if mode == "concealment" else PRIOR_MAX_RATIO


def plan_costs(
    samples: NDArray[np.float64], features: NDArray[np.float64], quantile: float = PLAN_QUANTILE
) -> NDArray[np.float64]:
    """(F,) the costs per metre to plan with, from (M, F) posterior weight samples (relative model).

    1. The *incumbent*: the candidate (a row of ``features``, the metres of the
       paths shown) that is cheapest on average over the samples (``-samples``
       are each sample's costs per metre), each sample's path costs over their mean.
    2. Each feature's cost in units of each sample's cost of the incumbent, at
       the posterior median for the features the incumbent crosses and at the
       ``quantile`` (an upper credible bound) for the others. The plan then
       leans on what the best path shown uses at its likely cost, and leaves
       that path for other terrain only where the answers say, with confidence,
       that the terrain is cheap: a planner that seeks the cheapest path would
       otherwise run into the features whose cost the belief underestimates
       most (the optimiser's curse), e.g. a terrain crossed by a few candidates
       for a few metres, or one no candidate crosses.

    Returns costs with the cheapest 1 and none over
    :data:`~backend.planning.costs.MAX_COST_RATIO`, as a costmap holds them.

    Examples
    --------
    >>> samples = -np.array([[1.0, 2.0, 1.0], [1.0, 2.0, 3.0]])  # feature 2 unsure
    >>> phi = np.array([[10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]])
    >>> plan_costs(samples, phi, quantile=1.0).round(9).tolist()  # the incumbent: feature 0
    [1.0, 2.0, 3.0]
    """
    cost = -np.asarray(samples, np.float64)
    phi = np.asarray(features, np.float64)
    if cost.ndim != 2 or phi.ndim != 2 or phi.shape[1] != cost.shape[1] or not len(phi):
        raise ValueError(
            f"plan_costs needs (M, F) samples and (K, F) candidate features; got shapes "
            f"{cost.shape} and {phi.shape}."
        )
    if not 0.5 <= quantile <= 1.0:
        raise ValueError(f"The planning quantile must be in [0.5, 1]; got {quantile}.")
    paths = cost @ phi.T
    incumbent = phi[int(np.argmin((paths / paths.mean(axis=1, keepdims=True)).mean(axis=0)))]
    unit = cost / (cost @ incumbent)[:, None]
    median, bound = np.quantile(unit, [0.5, quantile], axis=0)  # both levels, every feature
    out = np.where(incumbent > 0, median, bound)
    return np.minimum(out / float(out.min()), MAX_COST_RATIO)
