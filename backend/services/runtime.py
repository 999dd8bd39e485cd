"""What the services share within one process: settings, database, files and caches.

A :class:`Runtime` is made once per app. Every database session made by its
``session_factory`` carries it in ``Session.info``, so a service function needs
only the ``db`` argument (``runtime_of(db)``) to reach files and caches.

The scene files are stored in the database (:mod:`backend.store.blobs`), with
copies in the data dir. The caches here only ever hold what can be rebuilt from
the database: worlds loaded from scene files, candidate sets, visibility layers
and costmaps; the beliefs live in their worker processes
(:mod:`backend.services.beliefs`), which share chain states with other server
processes through Redis or the database when configured to.
"""

from __future__ import annotations

import threading
from collections.abc import Hashable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from backend.config import Settings
from backend.lru import LruCache
from backend.planning import Costmap
from backend.services.beliefs import BeliefPool
from backend.services.fits import FitPool
from backend.services.live import LiveView, ViewerPushes
from backend.sight import VisibilityCache
from backend.store import DataDir, make_engine, make_session_factory
from backend.store.blobs import CachedFileStore, DatabaseFileStore
from backend.store.chains import ChainSharing, RedisChainStore
from backend.world import World


class KeyedLocks:
    """One re-entrant lock per key (a labelling session), made on first use.

    Serialises one session's answers within this process; the database's unique
    constraints and row locks do it across processes.
    """

    def __init__(self) -> None:
        self._locks: dict[str, threading.RLock] = {}
        self._guard = threading.Lock()

    @contextmanager
    def hold(self, key: str) -> Iterator[None]:
        with self._guard:
            lock = self._locks.setdefault(key, threading.RLock())
        with lock:
            yield


@dataclass
class Runtime:
    """The process-wide state of one app."""

    settings: Settings
    engine: Engine
    session_factory: sessionmaker[Session]
    data: DataDir
    """The data dir: caches (copies of the scene files among them) and uploads in progress."""
    files: CachedFileStore
    """The scene files: in the database, with copies in the data dir (:mod:`backend.store.blobs`)."""
    admin_token: str = ""
    admin_token_made: bool = False
    """The token was made at this start (and is printed once)."""
    worlds: LruCache[tuple[str, str], World] = field(default_factory=lambda: LruCache(8))
    """By (scene id, fingerprint)."""
    visibility: VisibilityCache = field(default_factory=lambda: VisibilityCache(32))
    costmaps: LruCache[Hashable, Costmap] = field(default_factory=lambda: LruCache(16))
    """By costmap id, and the scenes' obstacle-only costmaps by (fingerprint, inflation)."""
    candidates: LruCache[str, Any] = field(default_factory=lambda: LruCache(512))
    """``backend.services.sessions.candidates.SessionCandidates`` by session id (the sessions
    service owns the type; the runtime only keeps the cache)."""
    studies: LruCache[Hashable, Any] = field(default_factory=lambda: LruCache(256))
    """``backend.services.studies``' shared candidate features and pooled fits, keyed by what
    they are computed from (a study's answers), so a fit is made once per new answer."""
    beliefs: BeliefPool = field(default_factory=lambda: BeliefPool(0))
    fits: FitPool = field(init=False)
    """Studies' pooled fits, off the request path; their results go into ``studies``."""
    session_locks: KeyedLocks = field(default_factory=KeyedLocks)
    live_viewer: LiveView | None = None
    """The running live 3D viewer, or None (the app starts it and sets it here)."""
    viewer_pushes: ViewerPushes = field(default_factory=ViewerPushes)

    def __post_init__(self) -> None:
        self.fits = FitPool(
            self.settings.study_fit_workers, self.studies, shared=fit_sharing(self.settings)
        )

    def clear_caches(self) -> None:
        """Forget everything held in memory (as a restart would)."""
        self.worlds.clear()
        self.visibility.clear()
        self.costmaps.clear()
        self.candidates.clear()
        self.studies.clear()
        self.beliefs.forget()

    def dispose(self) -> None:
        self.live_viewer = None
        self.viewer_pushes.shutdown()
        self.beliefs.shutdown()
        self.fits.shutdown()
        self.engine.dispose()


def chain_sharing(settings: Settings) -> ChainSharing:
    """Where this process's belief workers share chain states (:mod:`backend.store.chains`)."""
    kind = settings.resolved_belief_sharing
    if kind == "redis":
        if not settings.redis_url:
            raise ValueError(
                "STEALTHNAV_BELIEF_SHARING=redis needs REDIS_URL (e.g. redis://127.0.0.1:6379/0)."
            )
        return ChainSharing("redis", settings.redis_url, settings.redis_prefix)
    if kind == "database":
        return ChainSharing("database", settings.resolved_database_url)
    return ChainSharing()


def fit_sharing(settings: Settings) -> RedisChainStore | None:
    """Where this process shares studies' pooled fits: the belief chains' Redis, when they are
    shared there (the database has no table for fits: each process fits for itself)."""
    if settings.resolved_belief_sharing != "redis" or not settings.redis_url:
        return None
    return RedisChainStore(settings.redis_url, prefix=settings.redis_prefix, kind="fit")


def build_runtime(settings: Settings) -> Runtime:
    """The runtime for ``settings``: engine, session factory and data dir (made if missing)."""
    data = DataDir(settings.data_dir)
    engine = make_engine(settings.resolved_database_url)
    factory = make_session_factory(engine)
    token, made = data.admin_token(settings.admin_token)
    runtime = Runtime(
        settings=settings,
        engine=engine,
        session_factory=factory,
        data=data,
        files=CachedFileStore(DatabaseFileStore(factory), data),
        admin_token=token,
        admin_token_made=made,
        beliefs=BeliefPool(
            settings.belief_workers,
            sharing=chain_sharing(settings),
            nice=settings.belief_worker_nice,
        ),
    )
    factory.configure(info={"runtime": runtime})
    return runtime


def runtime_of(db: Session) -> Runtime:
    """The runtime a database session was made by."""
    runtime = db.info.get("runtime")
    if runtime is None:
        raise RuntimeError("This database session was not made by a service runtime.")
    return runtime
