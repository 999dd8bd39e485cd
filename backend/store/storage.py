"""Where the files that are a scene's truth live: a small interface, the data dir behind it today.

A scene row names its arrays (a native ``.npz``) by a name such as
``scenes/<id>.npz``; the scene service reads and writes them only through a
:class:`FileStore`. The service's store keeps the bytes in the database
(:class:`backend.store.blobs.DatabaseFileStore`) behind the data dir
(:class:`backend.store.files.DataDir`, itself a store) as a cache
(:class:`backend.store.blobs.CachedFileStore`), so the data dir holds nothing
that another process could not fetch again. An object store would fit the same
four calls.
"""

from __future__ import annotations

from typing import Protocol


class FileStore(Protocol):
    """Named bytes: written atomically and durably, read back whole, deleted."""

    def put(self, name: str, data: bytes) -> None:
        """Store ``data`` under ``name``, replacing what was there; durable when it returns."""
        ...

    def read(self, name: str) -> bytes:
        """The bytes under ``name``; ``FileNotFoundError`` when there are none."""
        ...

    def delete(self, name: str) -> None:
        """Forget ``name``; nothing happens when it is not stored."""
        ...

    def exists(self, name: str) -> bool:
        """Whether ``name`` is stored."""
        ...
