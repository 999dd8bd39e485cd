"""The data dir: where scene arrays and caches of derived arrays live on disk.

Layout under the data dir::

    stealthnav.db            the SQLite database (unless DATABASE_URL says otherwise)
    admin_token              the admin token made at first start (mode 0600)
    scenes/<id>.npz          a scene's arrays (native format), referenced by its row
    cache/visibility/...     visibility and concealment features per (world, adversary)
    cache/costmaps/<id>.npy  a costmap's Nav2 values, rebuilt from its row if missing
    tmp/                     uploads and files being written, moved into place when done

Every file is written to ``tmp/`` first and renamed into place, so a reader never
sees half a file and a crash leaves nothing half-made where it counts.
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


class DataDir:
    """Paths and atomic writes under one data dir."""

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

    def scene_file(self, scene_id: str) -> Path:
        return self.root / "scenes" / f"{scene_id}.npz"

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

    def write_arrays(self, path: Path, **arrays: NDArray[np.generic]) -> None:
        """Save named arrays as an uncompressed .npz at ``path`` atomically."""
        buf = io.BytesIO()
        np.savez(buf, **arrays)  # type: ignore[arg-type]
        self.write_bytes(path, buf.getvalue())

    def write_array(self, path: Path, array: NDArray[np.generic]) -> None:
        """Save one array as .npy at ``path`` atomically."""
        buf = io.BytesIO()
        np.save(buf, array)
        self.write_bytes(path, buf.getvalue())
