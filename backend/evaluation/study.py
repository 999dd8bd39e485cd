"""A simulated study: many person-like annotators on one candidate set, pooled into one model.

:func:`simulate_study` runs what a study of the service runs: one mission, one
shared candidate set (:func:`~backend.learning.candidates.learner_candidates`),
annotators assigned to the conditions in turn (0, 1, 0, 1, ...), each labelling
in a session of their own whose learner chooses the pairs with its
condition's acquisition (as a session does, the sides A/B by a seeded coin).
Every annotator is a :class:`~backend.learning.person.PersonLikeAnnotator` on
the person's costmap (:class:`~backend.evaluation.people.SessionSetup`) with
noise of their own, drawn around the defaults (steepness 25, lapse 0.1,
threshold 2 %); the careless ones (the last ``n_careless``) click A or B at
random. The answers are then pooled (:func:`~backend.learning.pooled.fit_pooled`)
and naively pooled (:func:`~backend.learning.pooled.fit_naive`).

The measures are those of :mod:`backend.evaluation.people` (one home per rule):
the mission planned on learned weights and scored on the person's costmap
(:func:`~backend.evaluation.people.mission_score`: traversability regret in
per cent, concealment gap in points), and the alignment (cosine) of the
learned weights with the person's (:func:`weights_alignment`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.evaluation.experiment import Mission, true_weights
from backend.evaluation.people import (
    SessionSetup,
    cost_per_metre,
    mission_score,
    person_concealment_weights,
    thesis_person_weights,
)
from backend.learning.alignment import alignment
from backend.learning.candidates import learner_candidates
from backend.learning.config import LearnerConfig
from backend.learning.optimizer import select_batch, select_query
from backend.learning.person import PersonLikeAnnotator, PersonNoise
from backend.learning.pooled import (
    AnnotatorAnswers,
    PooledModel,
    fit_naive,
    fit_pooled,
)
from backend.sight import visibility
from backend.world import World

CARELESS = PersonNoise(lapse=1.0)
"""A careless annotator: every answer a random click on A or B."""
TRUTH_SPREAD = 0.15
"""Spread of the hidden group weights around the thesis's base values (as the evaluation has it)."""


@dataclass(frozen=True)
class StudyCondition:
    """One arm of a study: a name and the learner its sessions run."""

    name: str
    config: LearnerConfig = field(default_factory=LearnerConfig.default)


@dataclass(frozen=True)
class SimulatedAnnotator:
    """One annotator's session in a simulated study."""

    name: str
    condition: str
    careless: bool
    noise: PersonNoise
    answers: AnnotatorAnswers
    """Their answers (skips left out), the pairs as shown (A, B)."""
    seconds: tuple[float, ...]
    """Each answer's response time."""
    weights: NDArray[np.float64]
    """The weights their own session learned (to plan with)."""
    uninformed: tuple[int, ...]


@dataclass(frozen=True)
class SimulatedStudy:
    """A simulated study: the mission, the shared candidates, every session, the fits."""

    setup: SessionSetup
    features: NDArray[np.float64]
    """(K, d) the shared candidates' features."""
    conditions: tuple[StudyCondition, ...]
    annotators: tuple[SimulatedAnnotator, ...]
    timeline: tuple[tuple[str, int, int, int], ...]
    """(annotator, a, b, choice) in the order given (annotators in turn, answer by answer)."""
    pooled: PooledModel
    naive: PooledModel
    seed: int

    @property
    def informed(self) -> NDArray[np.bool_]:
        """(d,) the features the shared candidates vary (the others no answer can inform)."""
        return np.ptp(self.features, axis=0) > 1e-12

    @property
    def config(self) -> LearnerConfig:
        """The pool's learner: the first condition's (every condition shares the features)."""
        return self.conditions[0].config

    def answers(
        self, *, careless: bool = True, condition: str | None = None, upto: int | None = None
    ) -> list[AnnotatorAnswers]:
        """The annotators' answers: with or without the careless, of one condition, the first ``upto``."""
        out = []
        for a in self.annotators:
            if (a.careless and not careless) or (
                condition is not None and a.condition != condition
            ):
                continue
            ans = a.answers
            if upto is not None:
                ans = AnnotatorAnswers(ans.name, ans.pairs[:upto], ans.choices[:upto])
            out.append(ans)
        return out

    def fit(
        self,
        answers: Sequence[AnnotatorAnswers],
        *,
        individual: bool = False,
        seed: int | None = None,
    ) -> PooledModel:
        """:func:`fit_pooled` of some of the study's answers, with the study's mode and seed
        (or ``seed``)."""
        return fit_pooled(
            self.features,
            answers,
            self.config,
            seed=self.seed if seed is None else seed,
            mode=self.setup.mode,
            individual=individual,
        )


def study_setup(world: World, mission: Mission, mode: str, seed: int = 0) -> SessionSetup:
    """The mission's crop of ``world`` and the person's costs in ``mode``.

    Traversability: the thesis costmap of the seed's hidden group weights
    (:func:`~backend.evaluation.experiment.true_weights`); concealment: a metre
    in the adversary's sight costs three hidden ones.
    """
    sub = world.crop(*mission.box)
    if mode == "traversability":
        truth = true_weights(world, np.random.default_rng([seed, 7]), TRUTH_SPREAD)
        weights = thesis_person_weights(sub, truth["traversability"])
        return SessionSetup(sub, mission.start, mission.goal, mode, None, weights)
    sight = visibility(sub, mission.adversary)
    return SessionSetup(
        sub, mission.start, mission.goal, mode, sight, person_concealment_weights(sub)
    )


def annotator_noise(rng: np.random.Generator) -> PersonNoise:
    """A person's own noise around the defaults: steepness 25, lapse 0.1, threshold 2 %
    (log-normal spreads: k from about 14 to 45, lapse 0.05 to 0.2, threshold 1.5 to 3 %)."""
    k, lapse, threshold = rng.standard_normal(3)
    return PersonNoise(
        steepness=25.0 * math.exp(0.3 * k),
        lapse=min(0.3, 0.1 * math.exp(0.35 * lapse)),
        threshold=0.02 * math.exp(0.2 * threshold),
    )


def _session(
    setup: SessionSetup,
    config: LearnerConfig,
    features: NDArray[np.float64],
    cells: list[NDArray[np.int64]],
    person: PersonLikeAnnotator,
    n_answers: int,
    seed: int,
    belief_samples: int,
) -> tuple[list[tuple[int, int, str, float]], NDArray[np.float64], tuple[int, ...]]:
    """One session: the learner picks each pair, the person answers (sides by a coin)."""
    k = features.shape[0]
    belief = config.belief(features.shape[1], seed=seed, n_samples=belief_samples, mode=setup.mode)
    belief = belief.update(features, [])
    rng = np.random.default_rng([seed, 17])
    sides = np.random.default_rng([seed, 19])
    asked: set[frozenset[int]] = set()
    pending: list[tuple[int, int]] = []
    shown: list[tuple[int, int, str, float]] = []
    for _ in range(min(n_answers, k * (k - 1) // 2)):
        if not pending:
            if config.batch is None:
                pending = [
                    select_query(
                        features, belief, acquisition=config.acquisition, asked=asked, rng=rng
                    )
                ]
            else:
                b = min(config.batch_size, k * (k - 1) // 2 - len(asked))
                pending = select_batch(
                    features, belief, b, acquisition=config.acquisition, method=config.batch,
                    asked=asked, rng=rng,
                )  # fmt: skip
        i, j = pending.pop(0)
        asked.add(frozenset((i, j)))
        if sides.random() < 0.5:
            i, j = j, i
        choice, seconds = person.respond(cells[i], cells[j])
        shown.append((i, j, choice, seconds))
        belief = belief.update(
            features, [(a, b, c) for a, b, c, _ in shown], [t for *_, t in shown]
        )
    uninformed = () if config.relative else belief.uninformed_groups
    return shown, np.asarray(config.weights(belief), np.float64), uninformed


def simulate_study(
    world: World,
    mission: Mission,
    n_annotators: int,
    n_careless: int,
    conditions: Sequence[StudyCondition],
    n_candidates: int = 15,
    n_answers: int = 30,
    seed: int = 0,
    *,
    mode: str = "traversability",
    belief_samples: int = 1000,
) -> SimulatedStudy:
    """A study of ``n_annotators`` person-like annotators (the last ``n_careless`` careless).

    Parameters
    ----------
    world, mission
        The terrain and the mission (start, goal, adversary, box) of
        :func:`~backend.evaluation.experiment.sample_missions`.
    conditions
        The study's arms, assigned in turn; they may differ in acquisition,
        batch and user model, not in the candidates' features.
    seed
        Seeds the candidates, every person and session, and the fits.

    Raises
    ------
    ValueError
        For no annotator or condition, more careless annotators than
        annotators, conditions whose candidates would differ, or a mission with
        fewer than two candidates.
    """
    if n_annotators < 1 or not conditions:
        raise ValueError("A study needs at least one annotator and one condition.")
    if not 0 <= n_careless <= n_annotators:
        raise ValueError(
            f"n_careless must be between 0 and the {n_annotators} annotators; got {n_careless}."
        )
    first = conditions[0].config
    for c in conditions:
        if (c.config.features, c.config.cover_groups) != (first.features, first.cover_groups):
            raise ValueError(
                f"Condition {c.name!r} would show other candidates: every condition of a study "
                "shares the candidate set, so their features and group cover must be the same."
            )
    names = [c.name for c in conditions]
    if len(set(names)) != len(names):
        raise ValueError("Each condition of a study needs a name of its own.")
    setup = study_setup(world, mission, mode, seed)
    cand = learner_candidates(
        setup.world,
        setup.start,
        setup.goal,
        first,
        mode=mode,
        k=n_candidates,
        seed=seed,
        sight=setup.sight,
        contrast=True,
    )
    if len(cand) < 2:
        raise ValueError("Fewer than two candidates: no pair to ask.")
    phi = cand.features
    cells = [t.cells for t in cand.trajectories]
    noise_rng = np.random.default_rng([seed, 31])
    annotators = []
    for n in range(n_annotators):
        careful_noise = annotator_noise(
            noise_rng
        )  # drawn for everyone: the careless change nothing else
        careless = n >= n_annotators - n_careless
        noise = CARELESS if careless else careful_noise
        cond = conditions[n % len(conditions)]
        person = setup.person(noise, seed=1000 * seed + n)
        shown, weights, uninformed = _session(
            setup, cond.config, phi, cells, person, n_answers, 1000 * seed + n, belief_samples
        )
        kept = [(a, b, c) for a, b, c, _ in shown if c != "skip"]
        annotators.append(
            SimulatedAnnotator(
                name=f"annotator{n + 1}",
                condition=cond.name,
                careless=careless,
                noise=noise,
                answers=AnnotatorAnswers.of(f"annotator{n + 1}", kept),
                seconds=tuple(t for *_, c, t in shown if c != "skip"),
                weights=weights,
                uninformed=uninformed,
            )
        )
    timeline = []
    for k in range(max(a.answers.n for a in annotators)):
        for a in annotators:
            if k < a.answers.n:
                i, j = a.answers.pairs[k]
                timeline.append((a.name, int(i), int(j), int(a.answers.choices[k])))
    everyone = [a.answers for a in annotators]
    return SimulatedStudy(
        setup=setup,
        features=phi,
        conditions=tuple(conditions),
        annotators=tuple(annotators),
        timeline=tuple(timeline),
        pooled=fit_pooled(phi, everyone, first, seed=seed, mode=mode),
        naive=fit_naive(phi, everyone, first, seed=seed, mode=mode, individual=False),
        seed=seed,
    )


def weights_alignment(
    setup: SessionSetup,
    config: LearnerConfig,
    weights: Any,
    informed: NDArray[np.bool_] | None = None,
) -> float:
    """Cosine of learned weights with the person's, over the ``informed`` features.

    Metres features: the raw cosine of minus the costs per metre (the length is
    identifiable, so nothing is centred). Thesis features: the centred cosine of
    the groups' costs per metre the weights stand for
    (:func:`~backend.evaluation.people.cost_per_metre`) with the person's.
    ``informed`` (default: all) keeps the features the candidates vary: no answer
    says anything of the others, whose learned values are the prior's.
    """
    w = np.asarray(weights, np.float64)
    if config.features == "metres":
        learned, true, how = w, setup.true_weights, "concealment"
    else:
        g = setup.world.n_groups
        learned = -cost_per_metre(config, w)[:g]
        true = -cost_per_metre(LearnerConfig(), setup.true_weights)[:g]
        how = "traversability"
    if informed is not None:
        keep = np.asarray(informed, bool)[: learned.size]
        learned, true = learned[keep], true[keep]
    return alignment(learned, true, how)


@dataclass(frozen=True)
class ModelFigures:
    """How well one model's weights do on the study's mission."""

    alignment: float
    score: float | None
    """Traversability regret in per cent, concealment gap in points (None: the plan failed)."""


def model_figures(
    study: SimulatedStudy, weights: Any, uninformed: Sequence[int] = ()
) -> ModelFigures:
    """Alignment and the planned mission's regret (or gap) of ``weights`` in ``study``."""
    row = mission_score(study.setup, study.config, np.asarray(weights, np.float64), uninformed)
    score = None
    if "regret" in row:
        score = 100.0 * float(row["regret"])
    elif "gap" in row:
        score = float(row["gap"])
    return ModelFigures(
        weights_alignment(study.setup, study.config, weights, study.informed), score
    )


def _uninformed(study: SimulatedStudy, model: PooledModel) -> tuple[int, ...]:
    return () if study.config.relative else model.uninformed_groups


@dataclass(frozen=True)
class StudyFigures:
    """A simulated study's figures: the pool beside its annotators and a naive pool."""

    pooled: ModelFigures
    pooled_careful: ModelFigures
    """The pooled model of the same study without the careless annotators."""
    naive: ModelFigures
    individual: dict[str, ModelFigures]
    """Each annotator's own session."""
    reliability: dict[str, float]
    careless: tuple[str, ...]

    @property
    def careless_lowest(self) -> bool:
        """Whether the careless annotators have the lowest reliabilities of all."""
        if not self.careless:
            return True
        worst_careless = max(self.reliability[n] for n in self.careless)
        careful = [r for n, r in self.reliability.items() if n not in self.careless]
        return not careful or worst_careless < min(careful)


def study_figures(study: SimulatedStudy) -> StudyFigures:
    """Alignment and regret of the pooled, the pooled-without-careless, the naive and each session."""
    careful = (
        study.fit(study.answers(careless=False))
        if any(a.careless for a in study.annotators)
        else study.pooled
    )
    return StudyFigures(
        pooled=model_figures(study, study.pooled.weights, _uninformed(study, study.pooled)),
        pooled_careful=model_figures(study, careful.weights, _uninformed(study, careful)),
        naive=model_figures(study, study.naive.weights, _uninformed(study, study.naive)),
        individual={
            a.name: model_figures(study, a.weights, a.uninformed) for a in study.annotators
        },
        reliability=dict(study.pooled.reliability),
        careless=tuple(a.name for a in study.annotators if a.careless),
    )


def seed_alignments(study: SimulatedStudy, n_seeds: int) -> list[float]:
    """The pooled model's alignment from the same answers fitted with ``n_seeds`` seeds.

    The first is the study's own fit (:attr:`SimulatedStudy.pooled`); seed ``s``
    of the others is the study's seed plus ``1000 * s``. The spread says how
    far the sampler's randomness alone moves the figure, answers unchanged.
    """
    if n_seeds < 1:
        raise ValueError(f"n_seeds must be at least 1; got {n_seeds}.")
    out = [weights_alignment(study.setup, study.config, study.pooled.weights, study.informed)]
    for s in range(1, n_seeds):
        model = study.fit(study.answers(), seed=study.seed + 1000 * s)
        out.append(weights_alignment(study.setup, study.config, model.weights, study.informed))
    return out


def condition_curve(
    study: SimulatedStudy, condition: str, at: Sequence[int] = (5, 10, 20, 30)
) -> dict[int, float]:
    """The pooled model's alignment from the first ``n`` answers of each of the condition's annotators."""
    out = {}
    for n in at:
        answers = study.answers(condition=condition, upto=n)
        if not answers:
            raise ValueError(f"No annotator of the study is in condition {condition!r}.")
        weights = study.fit(answers).weights
        out[int(n)] = weights_alignment(study.setup, study.config, weights, study.informed)
    return out
