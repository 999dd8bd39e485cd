"""Scene files in the database, so that every server process reads them, whatever its data dir.

:class:`DatabaseFileStore` is a :class:`~backend.store.storage.FileStore` whose
files are rows of ``stored_files`` (one binary column each), in whichever
database the service uses (SQLite, PostgreSQL): a process on another host,
with a data dir of its own, reads the scene another process stored.

:class:`CachedFileStore` puts the data dir in front of it: a read is served by
the local copy once one was made, a write goes to the database first and then
to the local copy, so the data dir holds nothing that cannot be fetched again.
Names are written once (a scene's file is named by its fresh id): a copy held
by another process is never stale.

:meth:`CachedFileStore.adopt` uploads files an existing data dir holds but the
database does not (an install from before scene files were stored there), so
that it upgrades without losing a scene.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Iterable

from sqlalchemy.orm import Session, sessionmaker

from backend.store.files import DataDir
from backend.store.repositories.files import StoredFileRepository
from backend.store.storage import FileStore

log = logging.getLogger(__name__)


class DatabaseFileStore:
    """Named bytes in the ``stored_files`` table; each call is a transaction of its own.

    Parameters
    ----------
    session_factory
        Sessions of the service's database.

    Examples
    --------
    >>> from sqlalchemy import create_engine
    >>> from backend.store import make_session_factory
    >>> from backend.store.models import Base
    >>> engine = create_engine("sqlite://")
    >>> Base.metadata.create_all(engine)
    >>> files = DatabaseFileStore(make_session_factory(engine))
    >>> files.put("scenes/x.npz", b"arrays")
    >>> files.read("scenes/x.npz"), files.exists("scenes/y.npz")
    (b'arrays', False)
    """

    def __init__(self, session_factory: sessionmaker[Session]) -> None:
        self._sessions = session_factory

    def put(self, name: str, data: bytes) -> None:
        """Store ``data`` under ``name``, replacing what was there; committed when it returns."""
        digest = hashlib.sha256(data).hexdigest()
        with self._sessions() as db:
            StoredFileRepository(db).put(name, bytes(data), digest)
            db.commit()

    def read(self, name: str) -> bytes:
        """The bytes under ``name``; ``FileNotFoundError`` when there are none.

        Raises ``OSError`` when the stored bytes do not match the digest stored with them.
        """
        with self._sessions() as db:
            row = StoredFileRepository(db).get(name)
            if row is None:
                raise FileNotFoundError(f"No file '{name}' is stored in the database.")
            data = bytes(row.data)
            if hashlib.sha256(data).hexdigest() != row.sha256:
                raise OSError(f"The file '{name}' stored in the database is damaged.")
            return data

    def delete(self, name: str) -> None:
        """Forget ``name``; nothing happens when it is not stored."""
        with self._sessions() as db:
            StoredFileRepository(db).delete(name)
            db.commit()

    def exists(self, name: str) -> bool:
        with self._sessions() as db:
            return StoredFileRepository(db).exists(name)

    def names(self, prefix: str = "") -> list[str]:
        """Every stored name (starting with ``prefix``), sorted."""
        with self._sessions() as db:
            return StoredFileRepository(db).names(prefix)


class CachedFileStore:
    """A :class:`~backend.store.storage.FileStore` (the database) with the data dir as its cache."""

    def __init__(self, store: FileStore, cache: DataDir) -> None:
        self.store = store
        self.cache = cache

    def put(self, name: str, data: bytes) -> None:
        """Store ``data`` under ``name`` in the store, then keep a local copy."""
        self.store.put(name, data)
        self.cache.put(name, data)

    def read(self, name: str) -> bytes:
        """The local copy of ``name``, or the store's (then kept locally)."""
        if self.cache.exists(name):
            try:
                return self.cache.read(name)
            except OSError:
                log.warning("reading '%s' from the database: its local copy is unreadable", name)
        data = self.store.read(name)
        self.cache.put(name, data)
        return data

    def delete(self, name: str) -> None:
        self.store.delete(name)
        self.cache.delete(name)

    def exists(self, name: str) -> bool:
        """Whether the store holds ``name`` (a local copy alone does not count)."""
        return self.store.exists(name)

    def adopt(self, names: Iterable[str]) -> list[str]:
        """Upload the named files the data dir holds but the store does not; return their names."""
        adopted = []
        for name in names:
            if name and not self.store.exists(name) and self.cache.exists(name):
                self.store.put(name, self.cache.read(name))
                adopted.append(name)
        return adopted
