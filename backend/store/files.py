"""The data dir: scene arrays, caches of derived arrays, and the admin token, on disk.

The data dir is a :class:`~backend.store.storage.FileStore` that the service
uses as the cache of the scene files stored in the database
(:mod:`backend.store.blobs`); the caches under ``cache/`` hold only what any
process can rebuild from the database.

Layout under the data dir::

    stealthnav.db            the SQLite database (unless DATABASE_URL says otherwise)
    admin_token              the admin token made at first start (mode 0600)
    scenes/<id>.npz          a copy of a scene's arrays (native format), stored in the database
    cache/visibility/...     visibility and concealment features per (world, adversary)
    cache/costmaps/<id>.npy  a costmap's Nav2 values, rebuilt from its row if missing
    tmp/                     uploads and files being written, moved into place when done

Every file is written to ``tmp/`` first and renamed into place, so a reader never
sees half a file and a crash leaves nothing half-made where it counts.
"""

from __future__ import annotations

import io
import os
import secrets
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

ADMIN_TOKEN_FILE = "admin_token"
"""The admin token made at first start, under the data dir (mode 0600)."""


class DataDir:
    """Paths and atomic writes under one data dir; a :class:`~backend.store.storage.FileStore`."""

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root).resolve()
        for sub in ("scenes", "cache/visibility", "cache/costmaps", "tmp"):
            (self.root / sub).mkdir(parents=True, exist_ok=True)

    @property
    def tmp(self) -> Path:
        return self.root / "tmp"

    def path(self, relative: str) -> Path:
        """The absolute path of a file a row names relative to the data dir."""
        return self.root / relative

    def relative(self, path: Path) -> str:
        return path.resolve().relative_to(self.root).as_posix()

    # ------------------------------------------------------------------ FileStore
    def put(self, name: str, data: bytes) -> None:
        """Store ``data`` under ``name`` (relative to the data dir), atomically and durably."""
        self.write_bytes(self._inside(name), data)

    def read(self, name: str) -> bytes:
        """The bytes stored under ``name``; ``FileNotFoundError`` when there are none."""
        return self._inside(name).read_bytes()

    def delete(self, name: str) -> None:
        """Forget ``name`` (nothing happens when it is not stored)."""
        self._inside(name).unlink(missing_ok=True)

    def exists(self, name: str) -> bool:
        return self._inside(name).is_file()

    def _inside(self, name: str) -> Path:
        path = (self.root / name).resolve()
        if not path.is_relative_to(self.root):
            raise ValueError(f"'{name}' is not a name inside the data dir.")
        return path

    # ------------------------------------------------------------------ caches
    def visibility_file(self, key: str) -> Path:
        return self.root / "cache" / "visibility" / f"{key}.npz"

    def costmap_file(self, costmap_id: str) -> Path:
        return self.root / "cache" / "costmaps" / f"{costmap_id}.npy"

    def cache_dir(self, name: str) -> Path:
        """A cache directory of its own for another component (e.g. the 3D viewer)."""
        d = self.root / "cache" / name
        d.mkdir(parents=True, exist_ok=True)
        return d

    @contextmanager
    def temporary(self, suffix: str = "") -> Iterator[Path]:
        """A fresh path in ``tmp/``, removed on exit unless it was moved away."""
        fd, name = tempfile.mkstemp(suffix=suffix, dir=self.tmp)
        os.close(fd)
        path = Path(name)
        try:
            yield path
        finally:
            path.unlink(missing_ok=True)

    def write_bytes(self, path: Path, data: bytes) -> None:
        """Write ``data`` to ``path`` atomically (temp file, fsync, rename)."""
        with self.temporary(suffix=path.suffix) as tmp:
            with open(tmp, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)

    def write_array(self, path: Path, array: NDArray[np.generic]) -> None:
        """Save one array as .npy at ``path`` atomically."""
        buf = io.BytesIO()
        np.save(buf, array)
        self.write_bytes(path, buf.getvalue())

    # ------------------------------------------------------------------ admin token
    def admin_token(self, configured: str | None = None) -> tuple[str, bool]:
        """The admin token and whether it was made just now.

        A ``configured`` token (``STEALTHNAV_ADMIN_TOKEN``) wins; otherwise the token kept
        in the data dir, made (and kept, readable by its owner only) on the first start,
        so restarts keep it.
        """
        if configured:
            return configured, False
        path = self.root / ADMIN_TOKEN_FILE
        token = secrets.token_urlsafe(24)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            kept = path.read_text().strip()
            if kept:
                return kept, False
            path.write_text(token)  # an empty file left by a crash at first start
            return token, True
        with os.fdopen(fd, "w") as f:
            f.write(token)
        return token, True
