"""How many steps asked for the belief workers of this host compute now, across server processes.

Speculation gives way to the steps asked for (:func:`backend.services.beliefs._yielding`).
The server processes of one host share its cores, so a worker speculating in one process
gives way to a step asked for in another as well: every belief worker of the host has a
slot in one small memory-mapped file (:class:`HostCounts`), holding its count and its
process id, and the host's count is the sum over the slots of live processes. A worker that
ends mid-step leaves its count in a slot whose process is gone, which no sum counts and a
later worker takes again. Processes on other hosts share no cores, and no file.

The file is ``/dev/shm/stealthnav-<uid>-urgent`` (the temporary directory where there is no
``/dev/shm``), or :data:`FILE_ENV`'s path.
"""

from __future__ import annotations

import fcntl
import mmap
import os
import tempfile
import threading
from pathlib import Path

import numpy as np

SLOTS = 1024
"""Belief workers a host's file has room for."""
FILE_ENV = "STEALTHNAV_URGENCY_FILE"
"""Environment variable naming another file (e.g. to keep a test run's servers apart)."""
_SLOT = np.dtype([("count", "<i8"), ("pid", "<i8")])


def default_path() -> Path:
    """The host's file (see the module docstring)."""
    if os.environ.get(FILE_ENV):
        return Path(os.environ[FILE_ENV])
    shm = Path("/dev/shm")
    base = shm if shm.is_dir() and os.access(shm, os.W_OK) else Path(tempfile.gettempdir())
    return base / f"stealthnav-{os.getuid()}-urgent"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process: alive
    return True


class HostCounts:
    """Every belief worker's count of the steps asked for it computes, on this host.

    ``value`` is the host's count; :meth:`claim` gives a worker its own slot.

    >>> import tempfile, pathlib
    >>> counts = HostCounts(pathlib.Path(tempfile.mkdtemp()) / "urgent")
    >>> mine = counts.claim()
    >>> with mine.get_lock():
    ...     mine.value += 2
    >>> counts.value
    2
    >>> mine.release(); counts.value
    0
    """

    def __init__(self, path: Path | str | None = None) -> None:
        self.path = Path(path) if path is not None else default_path()
        size = SLOTS * _SLOT.itemsize
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            with _locked(fd):
                if os.fstat(fd).st_size < size:
                    os.ftruncate(fd, size)
            self._map = mmap.mmap(fd, size)
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        self._slots = np.frombuffer(self._map, _SLOT)

    @property
    def value(self) -> int:
        """The steps asked for that the host's live belief workers compute now."""
        counts = self._slots["count"]
        total = 0
        for i in np.flatnonzero(counts > 0):
            if _alive(int(self._slots["pid"][i])):
                total += int(counts[i])
        return total

    def claim(self) -> HostSlot:
        """A slot of this process's own, its count 0 (a free one, or one whose process is gone)."""
        with _locked(self._fd):
            pids = self._slots["pid"]
            for i in range(SLOTS):
                pid = int(pids[i])
                if pid == 0 or not _alive(pid):
                    self._slots[i] = (0, os.getpid())
                    return HostSlot(self, i)
        raise RuntimeError(
            f"The host's belief workers fill all {SLOTS} slots of {self.path}: are processes "
            f"being started without end?"
        )


class HostSlot:
    """One worker's count in :class:`HostCounts`: ``value`` to read and set, under
    ``get_lock()`` (the threads of the worker; no other process writes this slot)."""

    def __init__(self, counts: HostCounts, index: int) -> None:
        self._counts = counts
        self.index = index
        self._lock = threading.Lock()

    def get_lock(self) -> threading.Lock:
        return self._lock

    @property
    def value(self) -> int:
        return int(self._counts._slots["count"][self.index])

    @value.setter
    def value(self, count: int) -> None:
        self._counts._slots["count"][self.index] = count

    def release(self) -> None:
        """Give the slot up (the worker is ending)."""
        self._counts._slots[self.index] = (0, 0)


class _locked:
    """The whole file locked against the host's other processes (claims, the first sizing)."""

    def __init__(self, fd: int) -> None:
        self._fd = fd

    def __enter__(self) -> None:
        fcntl.lockf(self._fd, fcntl.LOCK_EX)

    def __exit__(self, *_: object) -> None:
        fcntl.lockf(self._fd, fcntl.LOCK_UN)
