"""Studies: one labelling task given to many annotators, and one model pooled over all of them.

A study fixes a scene, a mode, a start, a goal (and an adversary for
concealment), a target number of answers and one or more conditions (a name
and the learner options of its sessions). Its candidate trajectories are made
once, when the study is made, and every session of the study compares exactly
those, so answers of different annotators are about the same pairs and can be
pooled and compared.

Invitations make one labelling session each, answered through the ordinary
session endpoints; the condition of each is the one with the fewest annotators
so far (ties go to the earlier condition). Each session asks ``repeats`` of its
earlier pairs again at positions drawn from the study's seed, with the sides
mirrored, to measure how consistent the annotator is; a session ends at the
study's target.

Everything derived -- the pooled model, the agreement, the learning curves --
is a pure function of the stored answers (and the study's seed), so it is the
same after a restart; fits are cached in the runtime by the answers they are
computed from. Fits run in the runtime's fit pool (:mod:`backend.services.fits`),
never in a request's thread: an answer to a study's session schedules its
study's fits (:func:`answer_stored`), and a request waits for a fit it needs
(:func:`pending_weights`, :func:`pending_curve`) without holding a worker.
"""

from __future__ import annotations

import csv
import io
from collections import Counter
from collections.abc import Callable, Hashable, Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from datetime import datetime
from functools import partial
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.learning.acquisition import Acquisition
from backend.learning.agreement import (
    consistency,
    krippendorff_alpha,
    pair_units,
    pairwise_agreement,
)
from backend.learning.candidates import learner_candidates
from backend.learning.config import LearnerConfig
from backend.learning.pooled import (
    CHOICE_NAMES,
    AnnotatorAnswers,
    PooledModel,
)
from backend.planning import Mode
from backend.planning.features import FeatureKind, feature_names
from backend.services import scenes
from backend.services import sessions as session_service
from backend.services.errors import ConflictError, found
from backend.services.fits import PooledFit
from backend.services.runtime import Runtime, runtime_of
from backend.services.sessions.labelling import (
    check_enough_candidates,
    check_mission,
    described_candidates,
    mission_columns,
)
from backend.store.models import (
    InvitationRow,
    StudyCandidateRow,
    StudyConditionRow,
    StudyRow,
    as_utc,
    new_id,
)
from backend.store.repositories import StudyAnswer, StudyRepository

DEFAULT_CONDITION = "default"
"""The name of the one condition of a study made without conditions."""
DEFAULT_REPEATS = 2
"""Earlier pairs each session of a study asks again, unless the study says otherwise."""
MAX_SEED = 2**31 - 1

CHOICE_CODES = {name: code for code, name in enumerate(CHOICE_NAMES)}
"""An answer as the pooled model takes it (A preferred, B preferred, about equal); skips say
nothing of the weights and are left out."""


def missing(study_id: str) -> str:
    """The sentence of an unknown study id."""
    return f"There is no study '{study_id}'."


# ---------------------------------------------------------------------- the views
@dataclass(frozen=True)
class ConditionView:
    """A condition of a study: a name, the learner options of its sessions, its progress."""

    name: str
    acquisition: Acquisition = field(metadata={"doc": "How its sessions choose the next pair."})
    feature_kind: FeatureKind = field(
        metadata={"doc": "Its sessions' features: 'metres' (the default learner) or 'thesis'."}
    )
    learner: dict[str, Any] = field(
        metadata={"doc": "The whole learner of its sessions (as a session's `learner`)."}
    )
    n_annotators: int = field(metadata={"doc": "Annotators invited under this condition."})
    n_answers: int = field(metadata={"doc": "Answers stored by its sessions, skips included."})


@dataclass(frozen=True)
class AnnotatorProgressView:
    """How far one annotator of a study has come."""

    annotator: str
    session_id: str
    condition: str
    n_answers: int
    target_answers: int
    complete: bool = field(metadata={"doc": "The annotator gave every answer the study asks."})


@dataclass(frozen=True)
class StudyView:
    """A study's summary: its task, its conditions and everyone's progress."""

    id: str
    name: str
    scene_id: str
    mode: Mode
    features: list[str] = field(metadata={"doc": "The group names, the order of every weight."})
    start: list[float]
    goal: list[float]
    adversary: list[float] | None
    n_candidates: int = field(metadata={"doc": "Candidates made, shared by every session."})
    requested: int
    target_answers: int = field(metadata={"doc": "Answers asked of each annotator."})
    repeats: int = field(
        metadata={"doc": "Earlier pairs each session asks again (sides mirrored)."}
    )
    seed: int
    message: str | None = field(
        metadata={"doc": "Why fewer candidates than requested were made, if so."}
    )
    conditions: list[ConditionView]
    n_annotators: int
    n_answers: int = field(metadata={"doc": "Answers of all annotators, skips included."})
    progress: list[AnnotatorProgressView] = field(
        metadata={"doc": "Every annotator in the order they were invited."}
    )
    created_at: datetime


@dataclass(frozen=True)
class InvitationView:
    """An annotator invited to a study: their own labelling session and its link."""

    annotator: str
    session_id: str
    token: str = field(metadata={"doc": "The session's token (X-Session-Token)."})
    url: str = field(metadata={"doc": "Opens the label page on this session."})
    condition: str


@dataclass(frozen=True)
class AnnotatorWeightsView:
    """One annotator within the pooled model."""

    session_id: str
    condition: str
    n_answers: int = field(metadata={"doc": "Answers that inform the weights (skips left out)."})
    mean: dict[str, float] = field(metadata={"doc": "This annotator's own posterior mean."})
    reliability: float = field(
        metadata={"doc": "0..1: how far the pooled model trusts this annotator.", "ge": 0, "le": 1}
    )
    rationality: float = field(metadata={"doc": "The annotator's inferred rationality."})
    lapse: float = field(metadata={"doc": "The inferred share of random clicks."})


@dataclass(frozen=True)
class PooledWeightsView:
    """The pooled model of every annotator's answers."""

    mode: Mode
    features: list[str]
    mean: dict[str, float] = field(metadata={"doc": "Unit-norm reward weights; higher is better."})
    std: dict[str, float] = field(metadata={"doc": "Spread of the pooled belief per group."})
    weights: dict[str, float] = field(
        metadata={
            "doc": 'The weights a costmap layer `{"study_id"}` plans with (the mean for '
            "thesis features; minus the costs per metre for metres features)."
        }
    )
    feature_kind: FeatureKind = field(
        metadata={"doc": "What the weights are of: 'metres' or 'thesis' features."}
    )
    n_annotators: int = field(metadata={"doc": "Annotators with at least one informative answer."})
    n_answers: int = field(metadata={"doc": "Informative answers pooled (skips left out)."})
    annotators: dict[str, AnnotatorWeightsView]
    uninformed: list[str] = field(
        metadata={"doc": "Groups with the same share in every candidate: no answer informs them."}
    )


@dataclass(frozen=True)
class PairAgreementView:
    """How often two annotators agree on the pairs both answered."""

    a: str
    b: str
    n_shared: int = field(metadata={"doc": "Pairs both answered (skips left out)."})
    agreement: float | None = field(
        metadata={"doc": "Share of those answered alike; null when they share none."}
    )


@dataclass(frozen=True)
class AgreementView:
    """Agreement between the annotators of a study, and each one's consistency."""

    krippendorff_alpha: float | None = field(
        metadata={
            "doc": "Nominal alpha over the pairs answered by two or more annotators (1 = full "
            "agreement, 0 = chance); null while no pair has two answers."
        }
    )
    n_units: int = field(metadata={"doc": "Pairs answered by two or more annotators."})
    pairs: list[PairAgreementView]
    consistency: dict[str, float | None] = field(
        metadata={
            "doc": "Per annotator, the share of repeated pairs answered the same (mirrored A/B "
            "accounted for); null before a repeat was answered."
        }
    )


@dataclass(frozen=True)
class CurvePointView:
    """The pooled model of one condition after some of its answers."""

    n_answers: int
    mean: dict[str, float]
    std: dict[str, float]


@dataclass(frozen=True)
class CurveView:
    """The pooled model's weights over answers, per condition (answers in the order given)."""

    mode: Mode
    features: list[str]
    conditions: dict[str, list[CurvePointView]]


@dataclass(frozen=True)
class StudyAnswerView:
    """One answer of a study, as the CSV export has it (its columns in this order)."""

    study: str
    condition: str
    annotator: str
    session: str
    query: str
    trajectories: str = field(
        metadata={"doc": "'A;B': the shown pair's indices in the study's shared candidate set."}
    )
    choice: str
    shown_at: datetime | None
    answered_at: datetime
    response_ms: float | None
    index: int = field(metadata={"doc": "The query's position in its session."})
    a_index: int
    b_index: int
    repeat: bool = field(metadata={"doc": "This query asked an earlier pair again (mirrored)."})
    repeat_of: str | None = field(metadata={"doc": "The query it repeats, if it is a repeat."})


@dataclass(frozen=True)
class StudyCandidateView:
    index: int
    points: list[list[float]]
    features: dict[str, float]


@dataclass(frozen=True)
class StudyExportView:
    """The whole record of a study: its summary, candidates, every answer, the pooled model."""

    study: StudyView
    candidates: list[StudyCandidateView]
    answers: list[StudyAnswerView]
    weights: PooledWeightsView


CSV_COLUMNS = tuple(f for f in StudyAnswerView.__dataclass_fields__)
"""The columns of ``answers.csv``, one per field of :class:`StudyAnswerView`."""


# ---------------------------------------------------------------------- helpers
def get_study(db: Session, study_id: str) -> StudyRow:
    """The study row, or :class:`NotFoundError`."""
    return found(StudyRepository(db).get(study_id), missing(study_id))


def pooling_config(conditions: Sequence[StudyConditionRow]) -> LearnerConfig:
    """The learner the pooled model assumes: the first condition's (its features and annotator
    model; answers of every condition are pooled, as they are about the same candidates)."""
    if not conditions:
        return LearnerConfig.default()
    return LearnerConfig.from_dict(conditions[0].learner)


def repeat_plan(seed: int, number: int, target: int, repeats: int) -> list[list[int]]:
    """[[position, source], ...]: where a session asks an earlier pair again, and which.

    Positions are drawn from 2 .. target-1 and each source before the position by at
    least one other query, never a repeat itself; deterministic from (seed, number).
    """
    if repeats <= 0 or target < 3:
        return []
    rng = np.random.default_rng([int(seed), int(number), 5])
    positions = sorted(
        int(p)
        for p in rng.choice(np.arange(2, target), size=min(repeats, target - 2), replace=False)
    )
    taken = set(positions)
    plan = []
    for p in positions:
        sources = [i for i in range(p - 1) if i not in taken]
        if sources:
            plan.append([p, int(sources[int(rng.integers(len(sources)))])])
    return plan


def _features(db: Session, study: StudyRow) -> NDArray[np.float64]:
    """(K, G) features of the study's shared candidates, as its sessions compute them."""
    runtime = runtime_of(db)

    def make() -> NDArray[np.float64]:
        world = scenes.get_world(db, study.scene_id)
        mode: Mode = study.mode  # type: ignore[assignment]  # stored from a Mode
        sight = check_mission(db, world, mode, _start(study), _goal(study), _adversary(study))
        points = [c.points for c in StudyRepository(db).candidates(study.id)]
        kind = pooling_config(StudyRepository(db).conditions(study.id)).features
        made = described_candidates(world, mode, sight, kind, points, _start(study), _goal(study))
        return np.array([t.features for t in made], np.float64)

    return runtime.studies.get_or_make(("features", study.id), make)


def _start(study: StudyRow) -> list[float]:
    return [study.start_x, study.start_y]


def _goal(study: StudyRow) -> list[float]:
    return [study.goal_x, study.goal_y]


def _adversary(study: StudyRow) -> list[float] | None:
    if study.adversary_x is None or study.adversary_y is None:
        return None
    return [study.adversary_x, study.adversary_y]


def _named(names: Sequence[str], values: Any) -> dict[str, float]:
    return dict(zip(names, (float(v) for v in np.asarray(values, np.float64)), strict=True))


# ---------------------------------------------------------------------- creating
def create_study(
    db: Session,
    *,
    name: str,
    scene_id: str,
    mode: Mode,
    start: Sequence[float],
    goal: Sequence[float],
    adversary: Sequence[float] | None = None,
    n_candidates: int = 15,
    target_answers: int = 30,
    repeats: int = DEFAULT_REPEATS,
    conditions: Sequence[tuple[str, LearnerConfig]] = (),
    seed: int = 0,
    trajectories: Sequence[Sequence[Sequence[float]]] = (),
) -> StudyView:
    """Check the task against the world, make its candidates once, store it with its conditions.

    ``trajectories`` (a robot's recorded drives, [[x, y], ...] each) join the made
    candidates, after them, checked as a session's given candidates are.

    ``conditions`` are (name, learner) in their order; none gives one condition,
    ``default``, with the default learner (:meth:`LearnerConfig.default`). The candidates
    are made by the first condition's learner's recipe (its features, its cover of the
    groups), and every session of every condition compares exactly them. Raises ``ValueError`` naming what is wrong:
    the start, goal or adversary (the sessions' own checks), fewer than two candidates
    possible, two conditions of one name, too many repeats for the target.
    """
    if not conditions:
        conditions = [(DEFAULT_CONDITION, LearnerConfig.default())]
    names = [c[0] for c in conditions]
    doubled = sorted(n for n, k in Counter(names).items() if k > 1)
    if doubled:
        raise ValueError(
            f"Two conditions are called {', '.join(repr(n) for n in doubled)}; give each "
            "condition a name of its own."
        )
    most = max(0, (target_answers - 2) // 2)
    if repeats > most:
        raise ValueError(
            f"{repeats} repeats are too many for {target_answers} answers: at most {most} "
            "(half of the answers after the first two); lower repeats or raise target_answers."
        )
    world = scenes.get_world(db, scene_id)
    sight = check_mission(db, world, mode, start, goal, adversary)
    learner = conditions[0][1]
    # A study pools every annotator's answers over these candidates: with a contrast pair for
    # each terrain, so that the answers can price every terrain on its own.
    made = learner_candidates(
        world,
        list(start),
        list(goal),
        learner,
        mode=mode,
        k=n_candidates,
        seed=seed,
        sight=sight,
        contrast=True,
    )
    given = described_candidates(world, mode, sight, learner.features, trajectories, start, goal)
    candidates = [*made.trajectories, *given]
    check_enough_candidates(candidates, made.message)
    study = StudyRow(
        id=new_id(),
        name=name,
        scene_id=scene_id,
        mode=mode,
        **mission_columns(start, goal, adversary),
        n_requested=n_candidates,
        target_answers=target_answers,
        repeats=repeats,
        seed=seed,
        features=list(feature_names(world, mode=mode, kind=learner.features)),
        message=made.message or None,
    )
    repo = StudyRepository(db)
    repo.add(study)
    repo.add_children(
        *(
            StudyCandidateRow(
                study_id=study.id,
                index=k,
                points=np.asarray(t.points, np.float64).round(4).tolist(),
            )
            for k, t in enumerate(candidates)
        ),
        *(
            StudyConditionRow(study_id=study.id, index=k, name=cname, learner=config.to_dict())
            for k, (cname, config) in enumerate(conditions)
        ),
    )
    db.commit()
    runtime_of(db).studies.put(
        ("features", study.id), np.array([t.features for t in candidates], np.float64)
    )
    return describe_study(db, study.id)


# ---------------------------------------------------------------------- reading
def describe_study(db: Session, study_id: str) -> StudyView:
    """A study's summary with its conditions and every annotator's progress."""
    return _summary(db, get_study(db, study_id))


def list_studies(db: Session) -> list[StudyView]:
    """Every study's summary, newest first."""
    return [_summary(db, s) for s in StudyRepository(db).all()]


def _summary(db: Session, study: StudyRow) -> StudyView:
    repo = StudyRepository(db)
    conditions = repo.conditions(study.id)
    invitations = repo.invitations(study.id)
    counts = repo.answer_counts(study.id)
    by_id = {c.id: c for c in conditions}
    per_condition: Counter[str] = Counter()
    annotators: Counter[str] = Counter()
    progress = []
    for inv in invitations:
        n = counts.get(inv.session_id, 0)
        cname = by_id[inv.condition_id].name
        per_condition[cname] += n
        annotators[cname] += 1
        progress.append(
            AnnotatorProgressView(
                annotator=inv.annotator,
                session_id=inv.session_id,
                condition=cname,
                n_answers=n,
                target_answers=study.target_answers,
                complete=n >= study.target_answers,
            )
        )
    return StudyView(
        id=study.id,
        name=study.name,
        scene_id=study.scene_id,
        mode=study.mode,  # type: ignore[arg-type]  # stored from a Mode
        features=list(study.features),
        start=_start(study),
        goal=_goal(study),
        adversary=_adversary(study),
        n_candidates=len(repo.candidates(study.id)),
        requested=study.n_requested,
        target_answers=study.target_answers,
        repeats=study.repeats,
        seed=study.seed,
        message=study.message,
        conditions=[
            ConditionView(
                name=c.name,
                acquisition=LearnerConfig.from_dict(c.learner).acquisition,
                feature_kind=LearnerConfig.from_dict(c.learner).features,
                learner=dict(c.learner),
                n_annotators=annotators[c.name],
                n_answers=per_condition[c.name],
            )
            for c in conditions
        ],
        n_annotators=len(invitations),
        n_answers=sum(counts.values()),
        progress=progress,
        created_at=as_utc(study.created_at),  # type: ignore[arg-type]  # never null
    )


# ---------------------------------------------------------------------- inviting
def invite(db: Session, study_id: str, annotators: Sequence[str]) -> list[InvitationView]:
    """One labelling session per annotator, each under the condition with fewest annotators.

    Raises ``ValueError`` for a name given twice, :class:`ConflictError` for an
    annotator already invited to the study (their link was given then; the token is
    not kept, so it cannot be given again).
    """
    study = get_study(db, study_id)
    doubled = sorted(n for n, k in Counter(annotators).items() if k > 1)
    if doubled:
        raise ValueError(
            f"{', '.join(repr(n) for n in doubled)} is given more than once; name each "
            "annotator once."
        )
    repo = StudyRepository(db)
    conditions = repo.conditions(study.id)
    taken = {inv.annotator for inv in repo.invitations(study.id)}
    already = [a for a in annotators if a in taken]
    if already:
        raise ConflictError(
            f"{', '.join(repr(a) for a in already)} {'is' if len(already) == 1 else 'are'} "
            f"already invited to study '{study.id}'; each annotator has one session (delete it "
            "to invite them again)."
        )
    points = [c.points for c in repo.candidates(study.id)]
    out = []
    for annotator in annotators:
        made, condition = _invite_one(db, study, conditions, points, annotator)
        out.append(
            InvitationView(
                annotator=annotator,
                session_id=made.id,
                token=made.token,
                url=f"/label?session={made.id}&token={made.token}",
                condition=condition.name,
            )
        )
    return out


INVITE_ATTEMPTS = 50
"""Reads of a study's invitations an invitation may take: each failed attempt means another
request's invitation took the number meanwhile, so N requests at once need at most N."""


def _invite_one(
    db: Session,
    study: StudyRow,
    conditions: Sequence[StudyConditionRow],
    points: Sequence[Any],
    annotator: str,
) -> tuple[Any, StudyConditionRow]:
    """Make ``annotator``'s session and invitation: the next number, the condition with the
    fewest annotators, both read again when another request's invitation came first."""
    repo = StudyRepository(db)
    for _ in range(INVITE_ATTEMPTS):
        invitations = repo.invitations(study.id)
        if any(inv.annotator == annotator for inv in invitations):
            raise ConflictError(
                f"'{annotator}' was invited to study '{study.id}' by another request just now."
            )
        load = Counter(inv.condition_id for inv in invitations)
        condition = min(conditions, key=lambda c: (load[c.id], c.index))
        number = 1 + max((inv.number for inv in invitations), default=-1)
        plan = repeat_plan(study.seed, number, study.target_answers, study.repeats)

        def attach(row: Any, condition: StudyConditionRow = condition, number: int = number,
                   plan: list[list[int]] = plan) -> list[object]:  # fmt: skip
            return [
                InvitationRow(
                    study_id=study.id,
                    annotator=annotator,
                    session_id=row.id,
                    condition_id=condition.id,
                    number=number,
                    repeat_plan=plan,
                )
            ]

        try:
            made = session_service.create_session(
                db,
                scene_id=study.scene_id,
                annotator=annotator,
                mode=study.mode,  # type: ignore[arg-type]  # stored from a Mode
                start=_start(study),
                goal=_goal(study),
                adversary=_adversary(study),
                n_candidates=len(points),
                learner=LearnerConfig.from_dict(condition.learner),
                seed=(study.seed + 1 + number) % MAX_SEED,
                shared=points,
                attach=attach,
            )
        except IntegrityError:
            # Another request's invitation took this number (or this annotator) meanwhile:
            # the unique (study, number) and (study, annotator) refused ours; read again.
            db.rollback()
            continue
        return made, condition
    raise ConflictError(
        f"Study '{study.id}' is taking many invitations at once; invite '{annotator}' again "
        "in a second."
    )


# ---------------------------------------------------------------------- answers
def _answers(db: Session, study: StudyRow) -> list[StudyAnswer]:
    return StudyRepository(db).answers(study.id)


def _repeat_sources(answers: Sequence[StudyAnswer]) -> dict[tuple[str, int], int]:
    """(session, position) -> the position it repeats, for every repeat of the answers."""
    out = {}
    for a in answers:
        for p, s in a.invitation.repeat_plan:
            out[(a.invitation.session_id, int(p))] = int(s)
    return out


def _annotator_answers(answers: Sequence[StudyAnswer]) -> list[AnnotatorAnswers]:
    """Every annotator's informative answers, the annotators in the order of their first
    informative answer (the order :func:`~backend.learning.pooled.pooled_curve` takes them
    in, so that a curve point over every answer is the weights' own fit, see
    :func:`_curve_plan`), then those with none yet in the order they were invited."""
    by: dict[str, tuple[int, list[list[int]], list[int]]] = {}
    first: dict[str, int] = {}
    for a in answers:
        code = CHOICE_CODES.get(a.answer.choice)
        entry = by.setdefault(a.invitation.annotator, (a.invitation.number, [], []))
        if code is not None:
            first.setdefault(a.invitation.annotator, len(first))
            entry[1].append([a.query.a_index, a.query.b_index])
            entry[2].append(code)
    return [
        AnnotatorAnswers(
            name=name,
            pairs=np.array(pairs, np.int64).reshape(-1, 2),
            choices=np.array(choices, np.int64),
        )
        for name, (_, pairs, choices) in sorted(
            by.items(), key=lambda kv: (first.get(kv[0], len(first)), kv[1][0])
        )
    ]


def _pooled_fit(
    db: Session, study: StudyRow, answers: Sequence[StudyAnswer]
) -> tuple[Hashable, Callable[[], PooledFit]]:
    """The key of the pooled model of ``answers`` (exactly these answers) and its fit's inputs."""
    annotators = _annotator_answers(answers)
    key = (
        "pooled",
        study.id,
        tuple(
            (a.name, tuple(map(tuple, a.pairs.tolist())), tuple(a.choices.tolist()))
            for a in annotators
        ),
    )

    def inputs() -> PooledFit:
        return PooledFit(
            kind="pooled",
            features=_features(db, study),
            config=pooling_config(StudyRepository(db).conditions(study.id)),
            seed=study.seed,
            mode=study.mode,
            annotators=tuple(annotators),
        )

    return key, inputs


def _pooled(db: Session, study: StudyRow, answers: Sequence[StudyAnswer]) -> PooledModel:
    """The pooled model of ``answers``: cached, or fitted in the fit pool (waited for here)."""
    key, inputs = _pooled_fit(db, study, answers)
    return runtime_of(db).fits.model(key, inputs, (study.id, "pooled")).result()


@dataclass(frozen=True)
class PendingWeights:
    """A study's pooled weights on their way: what they are fitted from, and the fit."""

    study: StudyRow
    answers: list[StudyAnswer]
    fit: Future[PooledModel]


def pending_weights(db: Session, study_id: str) -> PendingWeights:
    """The fit of every answer stored now: done when cached, else running in the fit pool
    (an answer started it) or started now, ahead of the background fits."""
    study = get_study(db, study_id)
    answers = _answers(db, study)
    key, inputs = _pooled_fit(db, study, answers)
    return PendingWeights(
        study, answers, runtime_of(db).fits.model(key, inputs, (study.id, "pooled"))
    )


@dataclass(frozen=True)
class FitStatusView:
    """Whether a study's pooled weights of every answer stored now are fitted yet."""

    ready: bool = field(
        metadata={"doc": "Fitted: GET .../weights answers at once (else when the fit ends)."}
    )
    n_answers: int = field(
        metadata={"doc": "Informative answers stored now: the fit made or being made pools them."}
    )
    message: str | None = field(
        metadata={"doc": "While not ready, what is going on, e.g. 'Updating the pooled weights "
                  "to 241 answers...'."}
    )  # fmt: skip


def fit_status(db: Session, study_id: str) -> FitStatusView:
    """Whether the pooled weights of every answer stored now are ready; when they are not
    fitted nor being fitted (a restart), their fit is started in the background."""
    study = get_study(db, study_id)
    answers = _answers(db, study)
    key, inputs = _pooled_fit(db, study, answers)
    n = sum(1 for a in answers if a.answer.choice in CHOICE_CODES)
    runtime = runtime_of(db)
    if runtime.fits.ready(key):
        return FitStatusView(ready=True, n_answers=n, message=None)
    runtime.fits.schedule(key, inputs, (study.id, "pooled"))
    return FitStatusView(
        ready=False,
        n_answers=n,
        message=f"Updating the pooled weights to {n} answer{'' if n == 1 else 's'}...",
    )


def answer_stored(db: Session, session_id: str) -> None:
    """An answer of ``session_id`` was stored or taken back: if the session is a study's,
    refit the study's pooled weights and its curve's newest points in the background."""
    invitation = StudyRepository(db).invitation_of_session(session_id)
    if invitation is None:
        return
    runtime = runtime_of(db)
    study_id = invitation.study_id
    runtime.fits.refresh(study_id, partial(refresh_fits, runtime, study_id))


def refresh_fits(runtime: Runtime, study_id: str) -> None:
    """Schedule the fits of a study's answers stored now (its weights, then the newest point
    of each condition's curve), in a database session of its own."""
    with runtime.session_factory() as db:
        study = StudyRepository(db).get(study_id)
        if study is None:
            return  # deleted meanwhile
        answers = _answers(db, study)
        key, inputs = _pooled_fit(db, study, answers)
        runtime.fits.schedule(key, inputs, (study.id, "pooled"))
        for condition, points in _curve_plan(db, study, answers, None):
            if points:
                point = points[-1]
                runtime.fits.schedule(
                    point.fit_key, point.inputs, (study.id, "curve", condition), also=point.also
                )


def study_weights(db: Session, study_id: str) -> PooledWeightsView:
    """The pooled model of every annotator's answers, with each annotator's place in it."""
    pending = pending_weights(db, study_id)
    return weights_view(db, pending, pending.fit.result())


def weights_view(db: Session, pending: PendingWeights, model: PooledModel) -> PooledWeightsView:
    """The pooled weights view of ``pending``'s fit, ``model``."""
    study, answers = pending.study, pending.answers
    names = list(study.features)
    repo = StudyRepository(db)
    conditions = {c.id: c.name for c in repo.conditions(study.id)}
    informative = {a.name: len(a.choices) for a in _annotator_answers(answers)}
    annotators = {}
    for inv in repo.invitations(study.id):
        if inv.annotator not in model.individual:
            continue
        annotators[inv.annotator] = AnnotatorWeightsView(
            session_id=inv.session_id,
            condition=conditions[inv.condition_id],
            n_answers=informative.get(inv.annotator, 0),
            mean=_named(names, model.individual[inv.annotator]),
            reliability=float(min(1.0, max(0.0, model.reliability[inv.annotator]))),
            rationality=float(model.rationality[inv.annotator]),
            lapse=float(model.lapse[inv.annotator]),
        )
    return PooledWeightsView(
        mode=study.mode,  # type: ignore[arg-type]  # stored from a Mode
        features=names,
        mean=_named(names, model.mean),
        std=_named(names, model.std),
        weights=_named(names, model.weights),
        feature_kind=pooling_config(repo.conditions(study.id)).features,
        n_annotators=len(annotators),
        n_answers=int(model.n_answers),
        annotators=annotators,
        uninformed=[names[g] for g in model.uninformed_groups],
    )


def study_weight_vector(
    db: Session, study_id: str
) -> tuple[StudyRow, NDArray[np.float64], FeatureKind]:
    """The study row and its pooled weights to plan with (G,), in its feature order (a costmap
    layer: the pooled model's ``weights`` (the posterior mean for the thesis's features), and
    what they are weights of ("thesis" or "metres", the pooled learner's features)."""
    study = get_study(db, study_id)
    model = _pooled(db, study, _answers(db, study))
    kind = pooling_config(StudyRepository(db).conditions(study.id)).features
    return study, np.asarray(model.weights, np.float64), kind


def study_agreement(db: Session, study_id: str) -> AgreementView:
    """Krippendorff's alpha over the shared pairs, pairwise agreement, each one's consistency.

    An annotator's value for a pair is their first answer to it (mirror-normalised: the
    sides a pair was shown on do not matter); a repeat's answer is compared with it for
    their consistency (:mod:`backend.learning.agreement`).
    """
    study = get_study(db, study_id)
    annotators = _annotator_answers(_answers(db, study))
    names = [inv.annotator for inv in StudyRepository(db).invitations(study.id)]
    units = pair_units(annotators)
    alpha = krippendorff_alpha(cast(Mapping[Hashable, Sequence[Hashable]], units))
    matrix = pairwise_agreement(annotators)
    where = {n: k for k, n in enumerate(matrix.names)}
    pair_views = []
    for i, a_name in enumerate(names):
        for b_name in names[i + 1 :]:
            p, q = where.get(a_name), where.get(b_name)
            if p is None or q is None:
                pair_views.append(PairAgreementView(a_name, b_name, 0, None))
                continue
            share = float(matrix.agreement[p, q])
            pair_views.append(
                PairAgreementView(
                    a_name, b_name, int(matrix.shared[p, q]), share if np.isfinite(share) else None
                )
            )
    by_name = {a.name: a for a in annotators}
    return AgreementView(
        krippendorff_alpha=None if alpha is None or not np.isfinite(alpha) else float(alpha),
        n_units=sum(1 for v in units.values() if len(v) >= 2),
        pairs=pair_views,
        consistency={n: (consistency(by_name[n]) if n in by_name else None) for n in names},
    )


def study_answers(db: Session, study_id: str) -> list[StudyAnswerView]:
    """Every answer of the study, in the order they were given."""
    study = get_study(db, study_id)
    answers = _answers(db, study)
    repeats = _repeat_sources(answers)
    query_at = {(a.invitation.session_id, a.query.index): a.query.id for a in answers}
    conditions = {c.id: c.name for c in StudyRepository(db).conditions(study.id)}
    out = []
    for a in answers:
        source = repeats.get((a.invitation.session_id, a.query.index))
        out.append(
            StudyAnswerView(
                study=study.id,
                condition=conditions[a.invitation.condition_id],
                annotator=a.invitation.annotator,
                session=a.invitation.session_id,
                query=a.query.id,
                index=a.query.index,
                trajectories=f"{a.query.a_index};{a.query.b_index}",
                a_index=a.query.a_index,
                b_index=a.query.b_index,
                choice=a.answer.choice,
                repeat=source is not None,
                repeat_of=None
                if source is None
                else query_at.get((a.invitation.session_id, source)),
                shown_at=as_utc(a.answer.shown_at),
                answered_at=as_utc(a.answer.answered_at),  # type: ignore[arg-type]  # never null
                response_ms=a.answer.response_ms,
            )
        )
    return out


def answers_csv(db: Session, study_id: str) -> str:
    """``answers.csv``: one row per answer, the columns of :data:`CSV_COLUMNS`, ISO times."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for row in study_answers(db, study_id):
        values = []
        for name in CSV_COLUMNS:
            value = getattr(row, name)
            if isinstance(value, datetime):
                value = value.isoformat()
            elif value is None:
                value = ""
            elif isinstance(value, bool):
                value = "true" if value else "false"
            values.append(value)
        writer.writerow(values)
    return buf.getvalue()


def export_study(db: Session, study_id: str) -> StudyExportView:
    """The whole record: the summary, the shared candidates, every answer, the pooled model."""
    study = get_study(db, study_id)
    names = list(study.features)
    features = _features(db, study)
    return StudyExportView(
        study=_summary(db, study),
        candidates=[
            StudyCandidateView(index=c.index, points=c.points, features=_named(names, features[k]))
            for k, c in enumerate(StudyRepository(db).candidates(study.id))
        ],
        answers=study_answers(db, study_id),
        weights=study_weights(db, study_id),
    )


CURVE_POINTS = 10
"""Points of a condition's learning curve by default, over the answers its study plans for."""


@dataclass(frozen=True)
class CurvePoint:
    """One point of a condition's curve: the key of its model and its fit's inputs."""

    key: Hashable
    inputs: Callable[[], PooledFit]
    weights: Hashable | None = None
    """The key of the study's weights when the point is their fit (every answer of the study),
    whose ``inputs`` are then the weights'."""

    @property
    def fit_key(self) -> Hashable:
        """The key of the fit that makes the point's model."""
        return self.key if self.weights is None else self.weights

    @property
    def also(self) -> Hashable | None:
        """The point's own key when another fit's model is kept under it too."""
        return None if self.weights is None else self.key


CurvePoints = list[tuple[str, list[CurvePoint]]]
"""Per condition (its name, in order), each curve point."""


def _curve_plan(
    db: Session, study: StudyRow, answers: Sequence[StudyAnswer], every: int | None
) -> CurvePoints:
    """Where each condition's curve has its points: after every ``every`` of its informative
    answers (in the order given) and after the last.

    By default a point comes every 1/:data:`CURVE_POINTS` of the answers the
    condition's annotators are to give (their number times the target), so the
    points stay where they are as answers come in: each point is a fit of the
    answers up to it, keyed by exactly them, and a new answer costs one fit.

    A point over every informative answer of the study (a study of one condition,
    its newest point) is the study's weights: :func:`~backend.learning.pooled.pooled_curve`'s
    point is :func:`~backend.learning.pooled.fit_pooled` of the same annotators in the
    same order, so the weights' fit makes it (kept under the point's key too, where it
    is found once later answers come), and an answer costs that one fit, not two of the
    same answers.
    """
    repo = StudyRepository(db)
    conditions = repo.conditions(study.id)
    config = pooling_config(conditions)
    invited = Counter(inv.condition_id for inv in repo.invitations(study.id))
    everyone = _annotator_answers(answers)
    total = sum(a.n for a in everyone)
    # Every annotator with an answer has an informative one: the curve leaves none out.
    weights = _pooled_fit(db, study, answers) if all(a.n for a in everyone) else None
    out: CurvePoints = []
    for c in conditions:
        seq = [
            (
                a.invitation.annotator,
                a.query.a_index,
                a.query.b_index,
                CHOICE_CODES[a.answer.choice],
            )
            for a in answers
            if a.invitation.condition_id == c.id and a.answer.choice in CHOICE_CODES
        ]
        planned = invited[c.id] * study.target_answers
        step = every if every is not None else max(1, -(-planned // CURVE_POINTS))
        ends = list(range(step, len(seq) + 1, step))
        if seq and (not ends or ends[-1] != len(seq)):
            ends.append(len(seq))
        points: list[CurvePoint] = []
        for end in ends:
            upto = tuple(seq[:end])
            key = ("curve", study.id, upto)
            if weights is not None and end == total:  # every answer of the study
                points.append(CurvePoint(key, weights[1], weights=weights[0]))
                continue

            def inputs(upto: tuple[tuple[str, int, int, int], ...] = upto) -> PooledFit:
                return PooledFit(
                    kind="curve", features=_features(db, study), config=config,
                    seed=study.seed, mode=study.mode, upto=upto,
                )  # fmt: skip

            points.append(CurvePoint(key, inputs))
        out.append((c.name, points))
    return out


@dataclass(frozen=True)
class PendingCurve:
    """A study's curve on its way: per condition, the fit of each of its points."""

    study: StudyRow
    fits: dict[str, list[Future[PooledModel]]]


def pending_curve(db: Session, study_id: str, *, every: int | None = None) -> PendingCurve:
    """The fits of the study's curve points (:func:`_curve_plan`): cached, running, or started."""
    study = get_study(db, study_id)
    fits = runtime_of(db).fits
    return PendingCurve(
        study,
        {
            name: [
                fits.model(p.fit_key, p.inputs, (study.id, "curve", name), also=p.also)
                for p in points
            ]
            for name, points in _curve_plan(db, study, _answers(db, study), every)
        },
    )


def curve_view(pending: PendingCurve, models: Mapping[str, Sequence[PooledModel]]) -> CurveView:
    """The curve of ``pending``'s fits, ``models`` (per condition, each point's)."""
    names = list(pending.study.features)
    return CurveView(
        mode=pending.study.mode,  # type: ignore[arg-type]  # stored from a Mode
        features=names,
        conditions={
            condition: [
                CurvePointView(
                    n_answers=int(m.n_answers), mean=_named(names, m.mean), std=_named(names, m.std)
                )
                for m in points
            ]
            for condition, points in models.items()
        },
    )


def study_curve(db: Session, study_id: str, *, every: int | None = None) -> CurveView:
    """The pooled model of each condition after every ``every`` of its answers (in the order
    given) and after the last (:func:`_curve_plan`), waited for here."""
    pending = pending_curve(db, study_id, every=every)
    return curve_view(pending, {c: [f.result() for f in fs] for c, fs in pending.fits.items()})


# ---------------------------------------------------------------------- deleting
def delete_study(db: Session, study_id: str) -> None:
    """Delete a study with its invitations and their sessions' answers."""
    runtime = runtime_of(db)
    get_study(db, study_id)
    repo = StudyRepository(db)
    session_ids = repo.session_ids(study_id)
    repo.delete(study_id)
    db.commit()
    for sid in session_ids:
        runtime.candidates.discard(sid)
        runtime.beliefs.forget(sid)

    def of_study(k: Hashable) -> bool:
        return isinstance(k, tuple) and len(k) > 1 and k[1] == study_id

    runtime.fits.forget(of_study)
    runtime.studies.discard_where(of_study)
