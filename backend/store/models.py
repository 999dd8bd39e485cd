"""The database tables (SQLAlchemy 2 declarative models).

Answers are the source of truth of a labelling session: the belief, the weights
and every snapshot can be rebuilt from them. A scene's arrays are a file stored
in the database (``stored_files``, behind :mod:`backend.store.blobs`), named by
the scene's row; the data dir keeps copies and derived arrays, caches that any
process rebuilds. ``belief_chains`` holds sessions' belief chain states that
processes share when no Redis is configured: derived too, rebuilt from the answers.

Ids are 32-character hex strings (uuid4), the same on every database.
"""

from __future__ import annotations

import uuid
from datetime import UTC, datetime
from typing import Any, Literal

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    DateTime,
    ForeignKey,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

# Stable constraint names, so that migrations name what they create the same way on
# SQLite and PostgreSQL and a later revision can drop them by name.
NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

ID = String(32)

SessionStatus = Literal["open", "complete"]
"""A labelling session is open while a pair is left to ask, complete when every pair was asked."""
SceneSource = Literal["demo", "upload"]
"""Where a scene came from: the built-in demo world, or an uploaded file."""


def new_id() -> str:
    """A fresh row id."""
    return uuid.uuid4().hex


def utcnow() -> datetime:
    """Now, timezone-aware UTC (SQLite hands it back naive; see ``as_utc``)."""
    return datetime.now(UTC)


def as_utc(value: datetime | None) -> datetime | None:
    """A stored timestamp as aware UTC (SQLite drops the zone on the way back)."""
    if value is None:
        return None
    return value if value.tzinfo is not None else value.replace(tzinfo=UTC)


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map = {
        dict[str, Any]: JSON,
        list[Any]: JSON,
        datetime: DateTime(timezone=True),
        str: String(200),
    }


class SceneRow(Base):
    """A world; its arrays are the native .npz file ``array_file``."""

    __tablename__ = "scenes"

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    name: Mapped[str]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    width: Mapped[int]
    height: Mapped[int]
    resolution: Mapped[float]
    origin_x: Mapped[float]
    origin_y: Mapped[float]
    classes: Mapped[list[Any]]
    groups: Mapped[dict[str, Any]]
    lethal: Mapped[list[Any]]
    fingerprint: Mapped[str] = mapped_column(String(64))
    array_file: Mapped[str] = mapped_column(String(300))
    source: Mapped[str] = mapped_column(String(20))
    """A :data:`SceneSource`."""
    source_detail: Mapped[dict[str, Any]]
    """The demo's seed and size, or the uploaded file's name."""
    attribution: Mapped[str] = mapped_column(Text, default="", server_default="")
    """Credit owed for the map data (e.g. OpenStreetMap's), shown wherever the map is."""


class LabelSession(Base):
    """One annotator labelling pairs of candidates between a start and a goal."""

    __tablename__ = "sessions"

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    scene_id: Mapped[str] = mapped_column(ForeignKey("scenes.id", ondelete="CASCADE"), index=True)
    annotator: Mapped[str]
    mode: Mapped[str] = mapped_column(String(20))
    start_x: Mapped[float]
    start_y: Mapped[float]
    goal_x: Mapped[float]
    goal_y: Mapped[float]
    adversary_x: Mapped[float | None]
    adversary_y: Mapped[float | None]
    n_requested: Mapped[int]
    acquisition: Mapped[str] = mapped_column(String(40))
    seed: Mapped[int]
    token_hash: Mapped[str] = mapped_column(String(64))
    features: Mapped[list[Any]]
    """Feature names (the groups, and with metres features "ungrouped" or "relief" and
    "exposed"), in the order of every feature vector of the session."""
    learner: Mapped[dict[str, Any]]
    """The learner's configuration (``LearnerConfig.to_dict``): the belief is rebuilt from the
    answers, this and the seed. Sessions made before it was stored have the thesis's."""
    message: Mapped[str | None] = mapped_column(Text)
    """Why fewer candidates than requested were made, if so."""
    status: Mapped[str] = mapped_column(String(20), default="open")
    """A :data:`SessionStatus`: 'open' while a pair is left to ask, 'complete' when every pair
    has been asked."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)


class CandidateRow(Base):
    """One candidate trajectory of a session: its points and its feature vector."""

    __tablename__ = "candidates"
    __table_args__ = (UniqueConstraint("session_id", "index"),)

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    session_id: Mapped[str] = mapped_column(ForeignKey("sessions.id", ondelete="CASCADE"))
    index: Mapped[int]
    points: Mapped[list[Any]]
    """[[x, y], ...] metres, map frame."""
    features: Mapped[list[Any]]
    """(G,) floats in the session's feature order."""


class QueryRow(Base):
    """A pair shown to the annotator: candidate ``a_index`` on the left (A), ``b_index`` right (B)."""

    __tablename__ = "queries"
    __table_args__ = (UniqueConstraint("session_id", "index"),)

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    session_id: Mapped[str] = mapped_column(ForeignKey("sessions.id", ondelete="CASCADE"))
    index: Mapped[int]
    """0-based position in the session: the number of answers given before it."""
    a_index: Mapped[int]
    b_index: Mapped[int]
    swapped: Mapped[bool] = mapped_column(Boolean)
    """The acquisition's pair (i, j) was shown as A = j, B = i (sides are randomised)."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    shown_at: Mapped[datetime | None]
    """When it was first sent to a client."""


class AnswerRow(Base):
    """The annotator's choice for one query; unique per (session, query)."""

    __tablename__ = "answers"
    __table_args__ = (UniqueConstraint("session_id", "query_id"),)

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    session_id: Mapped[str] = mapped_column(ForeignKey("sessions.id", ondelete="CASCADE"))
    query_id: Mapped[str] = mapped_column(ForeignKey("queries.id", ondelete="CASCADE"))
    choice: Mapped[str] = mapped_column(String(10))
    """'a', 'b', 'equal' or 'skip' (A is the left trajectory)."""
    annotator: Mapped[str]
    shown_at: Mapped[datetime | None]
    answered_at: Mapped[datetime] = mapped_column(default=utcnow)
    response_ms: Mapped[float | None]
    """answered_at - shown_at in milliseconds."""


class WeightSnapshot(Base):
    """The belief's weights right after an answer (for the export and the dashboard)."""

    __tablename__ = "weight_snapshots"

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    session_id: Mapped[str] = mapped_column(
        ForeignKey("sessions.id", ondelete="CASCADE"), index=True
    )
    answer_id: Mapped[str] = mapped_column(
        ForeignKey("answers.id", ondelete="CASCADE"), unique=True
    )
    n_answers: Mapped[int]
    mean: Mapped[list[Any]]
    std: Mapped[list[Any]]
    convergence: Mapped[float]
    centred: Mapped[bool] = mapped_column(Boolean)
    """The weights are mean-centred (traversability: only differences between groups count)."""
    uninformed: Mapped[list[Any]]
    """Groups no answer can inform (the same share in every candidate)."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class CostmapRow(Base):
    """A built costmap: the resolved recipe (so it can be rebuilt) and a cached .npy file."""

    __tablename__ = "costmaps"

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    scene_id: Mapped[str] = mapped_column(ForeignKey("scenes.id", ondelete="CASCADE"), index=True)
    spec: Mapped[dict[str, Any]]
    """The request as the client sent it."""
    traversability_weights: Mapped[list[Any] | None]
    concealment_weights: Mapped[list[Any] | None]
    context_traversability: Mapped[float]
    context_concealment: Mapped[float]
    adversary_x: Mapped[float | None]
    adversary_y: Mapped[float | None]
    inflation: Mapped[dict[str, Any]]
    keepout: Mapped[list[Any]] = mapped_column(default=list, server_default="[]")
    """The keep-out zones, each ``{"name", "polygon", "holes"}`` (``KeepoutZone.to_dict``)."""
    features: Mapped[dict[str, Any]] = mapped_column(default=dict, server_default="{}")
    """What each layer's weights are weights of, by mode: "thesis" or "metres" (a layer not
    named: "thesis", as every costmap made before this was stored)."""
    width: Mapped[int]
    height: Mapped[int]
    stats: Mapped[dict[str, Any]]
    array_file: Mapped[str] = mapped_column(String(300))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class MissionRow(Base):
    """A planned path over a costmap and its metrics."""

    __tablename__ = "missions"

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    scene_id: Mapped[str] = mapped_column(ForeignKey("scenes.id", ondelete="CASCADE"), index=True)
    costmap_id: Mapped[str] = mapped_column(ForeignKey("costmaps.id", ondelete="CASCADE"))
    start_x: Mapped[float]
    start_y: Mapped[float]
    goal_x: Mapped[float]
    goal_y: Mapped[float]
    path: Mapped[list[Any]]
    length_m: Mapped[float]
    unconcealed_fraction: Mapped[float | None]
    cost: Mapped[float]
    failure: Mapped[str | None]
    planning_ms: Mapped[float]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class IocFitRow(Base):
    """Weights fitted to driven demonstrations by maximum-entropy IOC."""

    __tablename__ = "ioc_fits"

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    scene_id: Mapped[str] = mapped_column(ForeignKey("scenes.id", ondelete="CASCADE"), index=True)
    mode: Mapped[str] = mapped_column(String(20))
    adversary_x: Mapped[float | None]
    adversary_y: Mapped[float | None]
    demonstrations: Mapped[list[Any]]
    weights: Mapped[list[Any]]
    """(G,) floats in the scene's group order."""
    iterations: Mapped[int]
    log_likelihood: Mapped[float]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class StudyRow(Base):
    """One labelling task given to many annotators: its scene, mission and shared candidates.

    Every session of the study (one per invitation) is given the same candidate
    set, so that answers of different annotators are about the same trajectories.
    """

    __tablename__ = "studies"

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    name: Mapped[str]
    scene_id: Mapped[str] = mapped_column(ForeignKey("scenes.id", ondelete="CASCADE"), index=True)
    mode: Mapped[str] = mapped_column(String(20))
    start_x: Mapped[float]
    start_y: Mapped[float]
    goal_x: Mapped[float]
    goal_y: Mapped[float]
    adversary_x: Mapped[float | None]
    adversary_y: Mapped[float | None]
    n_requested: Mapped[int]
    target_answers: Mapped[int]
    """Answers each annotator gives; a study session is complete when it has them."""
    repeats: Mapped[int]
    """Earlier pairs each session asks again (mirrored A/B), to measure consistency."""
    seed: Mapped[int]
    features: Mapped[list[Any]]
    """Group names, in the order of every weight vector of the study."""
    message: Mapped[str | None] = mapped_column(Text)
    """Why fewer candidates than requested were made, if so."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)


class StudyCandidateRow(Base):
    """One trajectory of a study's shared candidate set (every session copies it)."""

    __tablename__ = "study_candidates"
    __table_args__ = (UniqueConstraint("study_id", "index"),)

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    study_id: Mapped[str] = mapped_column(ForeignKey("studies.id", ondelete="CASCADE"))
    index: Mapped[int]
    points: Mapped[list[Any]]
    """[[x, y], ...] metres, map frame (cell centres)."""


class StudyConditionRow(Base):
    """A condition of a study: a name and the learner options its sessions use."""

    __tablename__ = "study_conditions"
    __table_args__ = (UniqueConstraint("study_id", "index"), UniqueConstraint("study_id", "name"))

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    study_id: Mapped[str] = mapped_column(ForeignKey("studies.id", ondelete="CASCADE"))
    index: Mapped[int]
    """The condition's place in the study's order (ties of the balanced assignment go first)."""
    name: Mapped[str]
    learner: Mapped[dict[str, Any]]
    """The learner options of its sessions, e.g. ``{"acquisition": "mutual_information"}``."""


class InvitationRow(Base):
    """An annotator invited to a study: the one session made for them, and its condition."""

    __tablename__ = "invitations"
    __table_args__ = (
        UniqueConstraint("study_id", "annotator"),
        UniqueConstraint("study_id", "number"),  # two requests at once cannot take one number
    )

    id: Mapped[str] = mapped_column(ID, primary_key=True, default=new_id)
    study_id: Mapped[str] = mapped_column(ForeignKey("studies.id", ondelete="CASCADE"), index=True)
    annotator: Mapped[str]
    session_id: Mapped[str] = mapped_column(
        ForeignKey("sessions.id", ondelete="CASCADE"), unique=True
    )
    condition_id: Mapped[str] = mapped_column(ForeignKey("study_conditions.id", ondelete="CASCADE"))
    number: Mapped[int]
    """0-based order of invitation within the study (it seeds the session); unique in it."""
    repeat_plan: Mapped[list[Any]]
    """[[position, source], ...]: the query at ``position`` asks the pair of the query at
    ``source`` again, sides mirrored."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class StoredFile(Base):
    """A file's bytes under its name (a scene's arrays: ``scenes/<id>.npz``), readable by every process."""

    __tablename__ = "stored_files"

    name: Mapped[str] = mapped_column(String(300), primary_key=True)
    data: Mapped[bytes] = mapped_column(LargeBinary)
    size: Mapped[int] = mapped_column(BigInteger)
    sha256: Mapped[str] = mapped_column(String(64))
    """Hex digest of ``data``, checked when the file is read back."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class BeliefChainRow(Base):
    """A session's belief chain state after some answers (``SamplingBelief.chain_bytes``).

    Derived: any process rebuilds it by replaying the answers; it only spares that replay.
    """

    __tablename__ = "belief_chains"

    key: Mapped[str] = mapped_column(String(100), primary_key=True)
    """The session id and a digest of the answers the state follows."""
    session_id: Mapped[str] = mapped_column(
        ForeignKey("sessions.id", ondelete="CASCADE"), index=True
    )
    n_answers: Mapped[int] = mapped_column(Integer)
    data: Mapped[bytes] = mapped_column(LargeBinary)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


__all__ = [
    "AnswerRow",
    "Base",
    "BeliefChainRow",
    "CandidateRow",
    "CostmapRow",
    "InvitationRow",
    "IocFitRow",
    "LabelSession",
    "MissionRow",
    "QueryRow",
    "SceneRow",
    "SceneSource",
    "SessionStatus",
    "StudyCandidateRow",
    "StudyConditionRow",
    "StudyRow",
    "StoredFile",
    "WeightSnapshot",
    "as_utc",
    "new_id",
    "utcnow",
]
