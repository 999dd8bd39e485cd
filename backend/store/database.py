"""Engines and sessions: SQLite (WAL mode) by default, any SQLAlchemy URL otherwise."""

from __future__ import annotations

from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker


def make_engine(url: str, *, derived: bool = False) -> Engine:
    """An engine for ``url``; SQLite files get WAL mode, foreign keys and a busy timeout.

    WAL lets readers go on while one writer commits; ``synchronous=FULL`` makes a
    commit durable before it returns, so an acknowledged answer survives a power
    cut; the busy timeout makes concurrent writers (other threads or processes)
    wait their turn instead of failing.

    ``derived=True`` is for derived state only (the belief chain states, which the
    answers rebuild), where a lost write or a failed statement costs a replay at
    most: a commit returns before its write-ahead log reaches the disk
    (PostgreSQL's ``synchronous_commit = off``, SQLite's ``synchronous=NORMAL``; a
    crash may lose the last such commits, never corrupt the database, and the
    answers, written through another engine, are not among them), and a PostgreSQL
    connection is not pinged before each use (a statement on a connection the
    server dropped fails once, and the pool replaces it).
    """
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite":
        engine = create_engine(
            url,
            connect_args={"timeout": 30, "check_same_thread": False},
            pool_size=20,
            max_overflow=20,
        )

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
            cursor = dbapi_connection.cursor()
            if parsed.database not in (None, "", ":memory:"):
                cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA synchronous=NORMAL" if derived else "PRAGMA synchronous=FULL")
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.execute("PRAGMA busy_timeout=30000")
            cursor.close()

        return engine
    engine = create_engine(url, pool_pre_ping=not derived, pool_size=20, max_overflow=20)
    if derived and parsed.get_backend_name() == "postgresql":

        @event.listens_for(engine, "connect")
        def _no_flush_wait(dbapi_connection: Any, _record: Any) -> None:
            cursor = dbapi_connection.cursor()
            cursor.execute("SET synchronous_commit TO OFF")  # for this connection's life
            cursor.close()
            dbapi_connection.commit()

    return engine


def make_session_factory(engine: Engine, **info: Any) -> sessionmaker[Session]:
    """Sessions that keep loaded rows usable after commit (responses are built after it).

    ``info`` is copied into every session's ``Session.info`` (the services find their
    runtime there).
    """
    return sessionmaker(engine, expire_on_commit=False, info=info)
