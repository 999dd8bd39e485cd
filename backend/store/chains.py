"""Belief chain states shared between server processes: in Redis, or in the database.

A session's belief after some answers is a pure function of (features, answers,
seed), so any process can rebuild it by replaying the answers; a shared chain
state (``SamplingBelief.chain_bytes``) only spares that replay. So a store here
may lose entries, expire them, or be unreachable for a while: every failure is a
miss (logged), never an error of the request.

Beside the chain states a store keeps, as small values, a step's result (the
belief's summary and the next pair, so that a process taking an answer another
process worked out ahead reads the pair instead of selecting it again) and
each session's number of stored answers (so that a process drops the work it
queued ahead for an answer another process has taken meanwhile), and claims:
which step a process is computing now, so that another waits for its result
(:meth:`ChainStore.wait_result`) instead of computing it too.

- :class:`RedisChainStore`: ``SET`` with an expiry under ``<prefix>chain:<key>``;
  the choice when several hosts share a Redis (``REDIS_URL``); with another
  ``kind`` it holds other derived values the same way (studies' pooled fits,
  ``<prefix>fit:<key>``);
- :class:`DatabaseChainStore`: rows of ``belief_chains`` in the service's
  database, the session's older states pruned as newer ones come;
- :class:`ChainSharing`: which of them a process uses, as a small value that
  crosses into the belief worker processes, each of which opens its own.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import redis
from sqlalchemy.exc import SQLAlchemyError

from backend.store.database import make_engine, make_session_factory
from backend.store.repositories.files import BeliefChainRepository

log = logging.getLogger(__name__)

SharingKind = Literal["redis", "database", "off"]
"""Where chain states are shared: Redis, the database, or nowhere (one process)."""

KEEP_ANSWERS_BEHIND = 2
"""The database keeps a session's states of the last few answers only (undo, speculation)."""

CLAIM_S = 10
"""How long a claim to compute a step holds: a process that claimed it and then failed (or
was killed) keeps no other from computing it for longer."""

POLL_S = 0.01
"""How often the database is asked for a result being waited for (Redis is waited on)."""

CLAIM_CHECK_POLLS = 5
"""Every this many polls, a wait in the database also looks whether the step is still claimed:
a claim given up (:meth:`ChainStore.release`) ends the wait."""


class ChainStore(Protocol):
    """Chain states by key: a miss is None, whatever the reason."""

    def get(self, key: str) -> bytes | None:
        """The state stored under ``key``, or None."""
        ...

    def put(self, key: str, *, session_id: str, n_answers: int, data: bytes) -> None:
        """Store ``data`` (the state after ``n_answers`` answers of ``session_id``) under ``key``."""
        ...

    def get_result(self, key: str) -> bytes | None:
        """The step result stored under ``key``, or None."""
        ...

    def put_result(self, key: str, *, session_id: str, n_answers: int, data: bytes) -> None:
        """Store a step's result (after ``n_answers`` answers of ``session_id``) under ``key``."""
        ...

    def claim(self, key: str, *, session_id: str, n_answers: int) -> bool:
        """Whether this process may compute the step whose result goes under ``key``: False
        when another process has claimed it (and is computing it) in the last
        :data:`CLAIM_S` seconds. An unreachable store says True: compute it."""
        ...

    def release(self, key: str) -> None:
        """Give up this process's claim on the step under ``key`` (it stopped computing it,
        to compute something more urgent): another process asking for it computes it."""
        ...

    def computing(self, key: str) -> bool:
        """Whether a process has claimed the step whose result goes under ``key`` (and is
        computing it) in the last :data:`CLAIM_S` seconds."""
        ...

    def wait_result(self, key: str, timeout_s: float) -> bytes | None:
        """The step result under ``key``, waiting up to ``timeout_s`` for it to be stored (or
        for the claim on it to be given up: then None)."""
        ...

    def answered(self, session_id: str) -> int | None:
        """How many answers ``session_id`` had when last marked, or None (unknown)."""
        ...

    def mark_answered(self, session_id: str, n_answers: int) -> None:
        """Note that ``session_id`` has ``n_answers`` answers stored now."""
        ...

    def close(self) -> None:
        """Let go of the connections."""
        ...


class _Failures:
    """Logs a store's failures at most once a minute: a Redis that is down is one line, not one per answer."""

    def __init__(self, what: str) -> None:
        self.what = what
        self._last = -1e9

    def note(self, exc: BaseException) -> None:
        now = time.monotonic()
        if now - self._last > 60.0:
            self._last = now
            log.warning("%s unavailable, replaying answers instead: %s", self.what, exc)


class RedisChainStore:
    """Chain states in Redis under ``<prefix><kind>:<key>``, each expiring after ``ttl_s``."""

    def __init__(
        self, url: str, *, prefix: str = "stealthnav:", ttl_s: int = 86_400, kind: str = "chain"
    ) -> None:
        # The client is made here, in the process that uses it (a worker process makes its own).
        self._socket_timeout_s = 2.0
        self._redis = redis.Redis.from_url(
            url, socket_timeout=self._socket_timeout_s, socket_connect_timeout=2.0
        )
        self._errors: tuple[type[BaseException], ...] = (redis.RedisError, OSError)
        self.prefix = prefix
        self.kind = kind
        self.ttl_s = int(ttl_s)
        self._failures = _Failures("Redis")

    def _get(self, name: str) -> bytes | None:
        try:
            value: Any = self._redis.get(f"{self.prefix}{name}")
        except self._errors as exc:
            self._failures.note(exc)
            return None
        return None if value is None else bytes(value)

    def _set(self, name: str, data: bytes) -> None:
        try:
            self._redis.set(f"{self.prefix}{name}", data, ex=self.ttl_s)
        except self._errors as exc:
            self._failures.note(exc)

    def get(self, key: str) -> bytes | None:
        return self._get(f"{self.kind}:{key}")

    def put(self, key: str, *, session_id: str, n_answers: int, data: bytes) -> None:
        self._set(f"{self.kind}:{key}", data)

    def get_result(self, key: str) -> bytes | None:
        return self._get(f"step:{key}")

    def put_result(self, key: str, *, session_id: str, n_answers: int, data: bytes) -> None:
        # The result, and a token in a list a process waiting for it pops (BLPOP), at once.
        done = f"{self.prefix}done:{key}"
        try:
            pipe = self._redis.pipeline(transaction=False)
            pipe.set(f"{self.prefix}step:{key}", data, ex=self.ttl_s)
            pipe.rpush(done, b"1")
            pipe.expire(done, CLAIM_S)
            pipe.execute()
        except self._errors as exc:
            self._failures.note(exc)

    def claim(self, key: str, *, session_id: str, n_answers: int) -> bool:
        try:
            return bool(self._redis.set(f"{self.prefix}running:{key}", b"1", nx=True, ex=CLAIM_S))
        except self._errors as exc:
            self._failures.note(exc)
            return True

    def release(self, key: str) -> None:
        done = f"{self.prefix}done:{key}"
        try:
            pipe = self._redis.pipeline(transaction=False)
            pipe.delete(f"{self.prefix}running:{key}")
            pipe.rpush(done, b"1")  # a process waiting for the result stops waiting
            pipe.expire(done, CLAIM_S)
            pipe.execute()
        except self._errors as exc:
            self._failures.note(exc)

    def computing(self, key: str) -> bool:
        try:
            return bool(self._redis.exists(f"{self.prefix}running:{key}"))
        except self._errors as exc:
            self._failures.note(exc)
            return False

    def wait_result(self, key: str, timeout_s: float) -> bytes | None:
        # Below the socket's timeout: a wait that ends is not a failure of the connection.
        wait = min(float(timeout_s), 0.9 * self._socket_timeout_s)
        done = f"{self.prefix}done:{key}"
        try:
            if self._redis.blpop([done], timeout=wait) is not None:
                self._redis.rpush(done, b"1")  # back for any other process waiting too
        except self._errors as exc:
            self._failures.note(exc)
            return None
        return self.get_result(key)

    def answered(self, session_id: str) -> int | None:
        value = self._get(f"answered:{session_id}")
        return None if value is None else int(value)

    def mark_answered(self, session_id: str, n_answers: int) -> None:
        self._set(f"answered:{session_id}", str(int(n_answers)).encode())

    def close(self) -> None:
        self._redis.close()


class DatabaseChainStore:
    """Chain states as rows of ``belief_chains`` in the database at ``url``."""

    def __init__(self, url: str) -> None:
        # Derived state: a commit need not wait for the disk, nor a connection be pinged
        # before each use (a lost state, or a failed statement, is a replay).
        self._engine = make_engine(url, derived=True)
        self._sessions = make_session_factory(self._engine)
        self._failures = _Failures("The database's belief chains")

    def get(self, key: str) -> bytes | None:
        try:
            with self._sessions() as db:
                data = BeliefChainRepository(db).get(key)
        except SQLAlchemyError as exc:
            self._failures.note(exc)
            return None
        return None if data is None else bytes(data)

    def put(
        self, key: str, *, session_id: str, n_answers: int, data: bytes, prune: bool = True
    ) -> None:
        try:
            with self._sessions() as db:
                BeliefChainRepository(db).put(
                    key, session_id, n_answers, data, keep=KEEP_ANSWERS_BEHIND if prune else None
                )
                db.commit()
        except SQLAlchemyError as exc:
            # Also a session deleted meanwhile (its foreign key), or two processes racing
            # to store one key: the state is derived, a lost write costs a replay at most.
            self._failures.note(exc)

    # Results and marks are rows of the same table under keys of their own (a chain state's
    # key is the session id, a colon and a hex digest), pruned with the session's states.
    def get_result(self, key: str) -> bytes | None:
        return self.get(f"{key}:step")

    def put_result(self, key: str, *, session_id: str, n_answers: int, data: bytes) -> None:
        self.put(f"{key}:step", session_id=session_id, n_answers=n_answers, data=data, prune=False)

    def claim(self, key: str, *, session_id: str, n_answers: int) -> bool:
        try:
            with self._sessions() as db:
                claimed = BeliefChainRepository(db).claim(
                    f"{key}:running", session_id, n_answers, hold_s=CLAIM_S
                )
                db.commit()
        except SQLAlchemyError as exc:
            self._failures.note(exc)
            return True
        return claimed

    def release(self, key: str) -> None:
        try:
            with self._sessions() as db:
                BeliefChainRepository(db).delete(f"{key}:running")
                db.commit()
        except SQLAlchemyError as exc:
            self._failures.note(exc)

    def computing(self, key: str) -> bool:
        try:
            with self._sessions() as db:
                return BeliefChainRepository(db).claimed(f"{key}:running", hold_s=CLAIM_S)
        except SQLAlchemyError as exc:
            self._failures.note(exc)
            return False

    def wait_result(self, key: str, timeout_s: float) -> bytes | None:
        deadline = time.monotonic() + float(timeout_s)
        polls = 0
        while True:
            data = self.get_result(key)
            if data is not None or time.monotonic() >= deadline:
                return data
            polls += 1
            if polls % CLAIM_CHECK_POLLS == 0 and not self.computing(key):
                return self.get_result(key)  # given up (released) or stored meanwhile
            time.sleep(POLL_S)

    def answered(self, session_id: str) -> int | None:
        value = self.get(f"{session_id}:answered")
        return None if value is None else int(value)

    def mark_answered(self, session_id: str, n_answers: int) -> None:
        self.put(f"{session_id}:answered", session_id=session_id, n_answers=n_answers,
                 data=str(int(n_answers)).encode(), prune=False)  # fmt: skip

    def close(self) -> None:
        self._engine.dispose()


@dataclass(frozen=True)
class ChainSharing:
    """Where a process's belief workers share chain states: picklable, opened in each worker."""

    kind: SharingKind = "off"
    url: str = ""
    """The Redis URL or the database URL (by ``kind``)."""
    prefix: str = "stealthnav:"
    """Redis keys' prefix (several deployments, or test runs, on one Redis)."""

    def open(self) -> ChainStore | None:
        """This process's store (None when sharing is off)."""
        if self.kind == "redis":
            return RedisChainStore(self.url, prefix=self.prefix)
        if self.kind == "database":
            return DatabaseChainStore(self.url)
        return None
