"""Belief updates and query selection, in worker processes with sessions pinned to them.

Updating a session's :class:`backend.learning.SamplingBelief` after an answer is
a Metropolis-Hastings run: tens of milliseconds of mostly small numpy steps
that hold the GIL. Run in the server's threads, twenty annotators answering at
once would stall each other and the event loop. So the work runs in worker
processes ("slots"), each session always on the same slot (by its id), where
the session's belief stays in memory between answers: one answer costs one
sampler run. A slot that has not seen the session (after a restart, or when
another server process took the previous answer) replays the stored answers
from the prior; the belief is deterministic from (answers, seed), so the
weights are the same either way.

With ``workers=0`` the same steps run in the calling thread (tests, small tools).
"""

from __future__ import annotations

import multiprocessing
import threading
from collections import OrderedDict
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

_CACHE_SIZE = 512


@dataclass(frozen=True)
class StepResult:
    """What a step gives back: the belief's summary and, if asked for, the next pair."""

    summary: dict[str, Any]
    """``SamplingBelief.summary``: features, mean, std, n_answers, convergence, centred..."""
    pair: tuple[int, int] | None
    """The acquisition's pair (i, j), or None when every pair was asked (or none was asked for)."""


class _Beliefs:
    """The beliefs held by one process, by session id (least recently used dropped first)."""

    def __init__(self) -> None:
        self._held: OrderedDict[str, Any] = OrderedDict()
        self._lock = threading.Lock()

    def step(
        self,
        session_id: str,
        features: NDArray[np.float64],
        answers: Sequence[tuple[int, int, str]],
        seed: int,
        group_names: Sequence[str],
        select: dict[str, Any] | None,
    ) -> StepResult:
        from backend.learning import SamplingBelief, select_query

        with self._lock:
            base = self._held.get(session_id)
        if base is None:
            base = SamplingBelief(features.shape[1], seed=seed)
        belief = base.update(features, list(answers))
        with self._lock:
            self._held[session_id] = belief
            self._held.move_to_end(session_id)
            while len(self._held) > _CACHE_SIZE:
                self._held.popitem(last=False)
        pair = None
        if select is not None:
            k = features.shape[0]
            asked = {frozenset(p) for p in select["asked"]}
            if len(asked) < k * (k - 1) // 2:
                i, j = select_query(
                    features,
                    belief,
                    acquisition=select["acquisition"],
                    asked=asked,
                    rng=np.random.default_rng([seed, select["index"], 1]),
                )
                pair = (int(i), int(j))
        return StepResult(summary=belief.summary(list(group_names)), pair=pair)

    def forget(self, session_id: str | None = None) -> None:
        with self._lock:
            if session_id is None:
                self._held.clear()
            else:
                self._held.pop(session_id, None)


_PROCESS_BELIEFS = _Beliefs()
"""The beliefs of a worker process."""


def _worker_step(*args: Any) -> StepResult:
    return _PROCESS_BELIEFS.step(*args)


def _worker_forget(session_id: str | None) -> None:
    _PROCESS_BELIEFS.forget(session_id)


def _worker_ready() -> bool:
    import backend.learning  # noqa: F401  # the first import is the slow part of a worker's start

    return True


class BeliefPool:
    """Belief steps on ``workers`` pinned worker processes (0: in the calling thread)."""

    def __init__(self, workers: int) -> None:
        self.workers = max(0, int(workers))
        self._local = _Beliefs()
        self._slots: list[ProcessPoolExecutor] = []
        self._lock = threading.Lock()

    def start(self) -> None:
        """Start the worker processes and wait until each has loaded the learning code."""
        with self._lock:
            if self._slots or self.workers == 0:
                return
            ctx = multiprocessing.get_context("spawn")
            self._slots = [
                ProcessPoolExecutor(max_workers=1, mp_context=ctx) for _ in range(self.workers)
            ]
            ready = [slot.submit(_worker_ready) for slot in self._slots]
        for f in ready:
            f.result()

    def _slot(self, session_id: str) -> ProcessPoolExecutor | None:
        if self.workers == 0:
            return None
        if not self._slots:
            self.start()
        return self._slots[int(session_id[:8], 16) % len(self._slots)]

    def step(
        self,
        session_id: str,
        features: NDArray[np.float64],
        answers: Sequence[tuple[int, int, str]],
        *,
        seed: int,
        group_names: Sequence[str],
        select: dict[str, Any] | None = None,
    ) -> StepResult:
        """The belief after ``answers`` (all, oldest first) and, with ``select``, the next pair.

        ``select`` is ``{"acquisition", "asked": [[i, j], ...], "index"}`` (``index`` is
        the query's position, which seeds the acquisition's randomness).
        """
        args = (session_id, np.asarray(features, np.float64), list(answers), int(seed),
                list(group_names), select)  # fmt: skip
        slot = self._slot(session_id)
        if slot is None:
            return self._local.step(*args)
        return slot.submit(_worker_step, *args).result()

    def forget(self, session_id: str | None = None) -> None:
        """Drop the belief of one session (or all) from memory, as a restart would."""
        self._local.forget(session_id)
        for slot in list(self._slots):
            slot.submit(_worker_forget, session_id).result()

    def shutdown(self) -> None:
        with self._lock:
            slots, self._slots = self._slots, []
        for slot in slots:
            slot.shutdown(wait=True, cancel_futures=True)
