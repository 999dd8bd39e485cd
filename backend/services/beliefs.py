"""Belief updates and query selection, in worker processes with sessions pinned to them.

Updating a session's :class:`backend.learning.SamplingBelief` after an answer is
a Metropolis-Hastings run: tens of milliseconds of mostly small numpy steps
that hold the GIL. Run in the server's threads, twenty annotators answering at
once would stall each other and the event loop. So the work runs in worker
processes ("slots"), each session always on the same slot (by its id), where
the session's beliefs stay in memory between answers: one answer costs one
sampler run. A slot that has not seen the session (after a restart, or when
another server process took the previous answer) replays the stored answers
from the prior; the belief is deterministic from (answers, seed), so the
weights are the same either way.

While the annotator looks at a pair, the slot works out, at low priority, the
belief and the next pair after each possible answer ("speculation"): the answer
then finds its result ready instead of waiting for the sampler. A request's own
step always goes before speculative ones. Because the belief is deterministic,
a speculative result is exactly what the step would have computed.

With ``workers=0`` the same steps run in the calling thread and nothing is
speculated (tests, small tools).
"""

from __future__ import annotations

import json
import multiprocessing
import queue
import threading
from collections import OrderedDict
from collections.abc import Sequence
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

_SESSIONS_HELD = 512
_BRANCHES_HELD = 8
SPECULATED = ("a", "b", "skip")
"""The answers worked out ahead: the two sides, and skip (no sampler run, only the next pair).
"About equal" is rarer; it is computed when it comes."""


@dataclass(frozen=True)
class StepResult:
    """What a step gives back: the belief's summary and, if asked for, the next pair."""

    summary: dict[str, Any]
    """``SamplingBelief.summary``: features, mean, std, n_answers, convergence, centred..."""
    pair: tuple[int, int] | None
    """The acquisition's pair (i, j), or None when every pair was asked (or none was asked for)."""


Answers = tuple[tuple[int, int, str], ...]


class _Beliefs:
    """The beliefs one process holds: per session, a few branches keyed by their answers."""

    def __init__(self) -> None:
        self._held: OrderedDict[str, OrderedDict[Answers, Any]] = OrderedDict()
        self._lock = threading.Lock()

    def _base(self, session_id: str, answers: Answers) -> Any:
        """The held belief sharing the longest prefix with ``answers`` (None if none held)."""
        with self._lock:
            branches = self._held.get(session_id)
            if not branches:
                return None
            self._held.move_to_end(session_id)

            def shared(key: Answers) -> int:
                n = 0
                while n < min(len(key), len(answers)) and key[n] == answers[n]:
                    n += 1
                return n

            return branches[max(branches, key=shared)]

    def _keep(self, session_id: str, answers: Answers, belief: Any) -> None:
        with self._lock:
            branches = self._held.setdefault(session_id, OrderedDict())
            branches[answers] = belief
            branches.move_to_end(answers)
            while len(branches) > _BRANCHES_HELD:
                branches.popitem(last=False)
            self._held.move_to_end(session_id)
            while len(self._held) > _SESSIONS_HELD:
                self._held.popitem(last=False)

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

        key: Answers = tuple((int(i), int(j), str(c)) for i, j, c in answers)
        base = self._base(session_id, key)
        if base is None:
            base = SamplingBelief(features.shape[1], seed=seed)
        belief = base.update(features, list(key))
        self._keep(session_id, key, belief)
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


# ---------------------------------------------------------------------- worker processes
def _slot_main(high: Any, low: Any, results: Any) -> None:
    """A worker process: take the next task, the urgent queue first, and send back its result."""
    import backend.learning  # noqa: F401  # loaded before the first task, not during it

    beliefs = _Beliefs()
    dropped: set[int] = set()
    results.put((0, True, "ready"))
    while True:
        try:
            task = high.get_nowait()
        except queue.Empty:
            try:
                task = low.get(timeout=0.005)
            except queue.Empty:
                continue
        if task is None:
            return
        task_id, kind, args = task
        if kind == "drop":  # speculation nobody will ask for any more: skip it when it comes
            dropped.update(args)
            continue
        if task_id in dropped:
            dropped.discard(task_id)
            results.put((task_id, True, None))
            continue
        try:
            if kind == "step":
                results.put((task_id, True, beliefs.step(*args)))
            else:
                beliefs.forget(*args)
                results.put((task_id, True, None))
        except Exception as exc:  # the caller re-raises it
            results.put((task_id, False, exc))


class _Slot:
    """One worker process with an urgent and a speculative task queue."""

    def __init__(self, ctx: Any) -> None:
        self._high, self._low, self._results = ctx.Queue(), ctx.Queue(), ctx.Queue()
        self._futures: dict[int, Future[Any]] = {}
        self._lock = threading.Lock()
        self._next = 1
        self.process = ctx.Process(
            target=_slot_main, args=(self._high, self._low, self._results), daemon=True
        )
        self.process.start()
        ready = self._results.get(timeout=300)
        if ready[2] != "ready":
            raise RuntimeError("A belief worker did not start.")
        self._reader = threading.Thread(target=self._read, name="belief-results", daemon=True)
        self._reader.start()

    def submit(self, kind: str, args: tuple[Any, ...], *, urgent: bool) -> Future[Any]:
        future: Future[Any] = Future()
        with self._lock:
            task_id = self._next
            self._next += 1
            self._futures[task_id] = future
        future.task_id = task_id  # type: ignore[attr-defined]  # for drop()
        (self._high if urgent else self._low).put((task_id, kind, args))
        return future

    def drop(self, futures: Sequence[Future[Any]]) -> None:
        """Tell the worker to skip these queued speculative tasks (their results go unused)."""
        ids = [f.task_id for f in futures if not f.done()]  # type: ignore[attr-defined]
        if ids:
            self._high.put((0, "drop", ids))

    def _read(self) -> None:
        while True:
            task_id, ok, value = self._results.get()
            if task_id is None:
                return
            with self._lock:
                future = self._futures.pop(task_id, None)
            if future is not None:
                if ok:
                    future.set_result(value)
                else:
                    future.set_exception(value)

    def stop(self) -> None:
        self._high.put(None)
        self.process.join(timeout=10)
        if self.process.is_alive():
            self.process.kill()
        self._results.put((None, True, None))
        with self._lock:
            for future in self._futures.values():
                future.cancel()
            self._futures.clear()


class BeliefPool:
    """Belief steps on ``workers`` pinned worker processes (0: in the calling thread)."""

    def __init__(self, workers: int) -> None:
        self.workers = max(0, int(workers))
        self._local = _Beliefs()
        self._slots: list[_Slot] = []
        self._lock = threading.Lock()
        self._speculative: dict[str, dict[str, Future[Any]]] = {}
        self._spec_lock = threading.Lock()

    def start(self) -> None:
        """Start the worker processes and wait until each has loaded the learning code."""
        with self._lock:
            if self._slots or self.workers == 0:
                return
            ctx = multiprocessing.get_context("spawn")
            self._slots = [_Slot(ctx) for _ in range(self.workers)]

    def _slot(self, session_id: str) -> _Slot | None:
        if self.workers == 0:
            return None
        if not self._slots:
            self.start()
        return self._slots[int(session_id[:8], 16) % len(self._slots)]

    @staticmethod
    def _key(answers: Sequence[tuple[int, int, str]], select: dict[str, Any] | None) -> str:
        return json.dumps([[list(a) for a in answers], select], sort_keys=True, default=str)

    @staticmethod
    def _answers(answers: Sequence[tuple[int, int, str]]) -> list[tuple[int, int, str]]:
        """``answers`` as plain (int, int, str) triples, as a worker process receives them."""
        return [(int(i), int(j), str(c)) for i, j, c in answers]

    @staticmethod
    def _step_args(
        session_id: str,
        features: NDArray[np.float64],
        answers: list[tuple[int, int, str]],
        seed: int,
        group_names: Sequence[str],
        select: dict[str, Any] | None,
    ) -> tuple[Any, ...]:
        """The arguments of a ``step``, in the order both the local and the worker step take."""
        return (session_id, np.asarray(features, np.float64), answers, int(seed),
                list(group_names), select)  # fmt: skip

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
        answers = self._answers(answers)
        args = self._step_args(session_id, features, answers, seed, group_names, select)
        slot = self._slot(session_id)
        if slot is None:
            return self._local.step(*args)
        with self._spec_lock:
            branches = self._speculative.get(session_id, {})
            ready = branches.get(self._key(answers, select))
            if ready is not None or select is not None:
                # Answered (or moved on): the other branches will not be asked for.
                self._speculative.pop(session_id, None)
                slot.drop([f for f in branches.values() if f is not ready])
        if ready is not None and not ready.cancelled():
            return ready.result()
        return slot.submit("step", args, urgent=True).result()

    def speculate(
        self,
        session_id: str,
        features: NDArray[np.float64],
        answers: Sequence[tuple[int, int, str]],
        *,
        seed: int,
        group_names: Sequence[str],
        pair: tuple[int, int],
        acquisition: str,
        asked: Sequence[Sequence[int]],
        index: int,
    ) -> None:
        """Start working out, at low priority, the steps after each answer to ``pair``.

        ``answers`` are those before the query; ``pair`` is (A's index, B's index) as
        shown; ``asked`` includes it; ``index`` is the query's position.
        """
        slot = self._slot(session_id)
        if slot is None:
            return
        select = {
            "acquisition": acquisition,
            "asked": sorted(sorted(int(x) for x in p) for p in asked),
            "index": index + 1,
        }
        base = self._answers(answers)
        futures = {}
        for choice in SPECULATED:
            branch = [*base, (int(pair[0]), int(pair[1]), choice)]
            args = self._step_args(session_id, features, branch, seed, group_names, select)
            futures[self._key(branch, select)] = slot.submit("step", args, urgent=False)
        with self._spec_lock:
            stale = self._speculative.get(session_id, {})
            self._speculative[session_id] = futures
        slot.drop(list(stale.values()))

    def is_speculating(self, session_id: str) -> bool:
        with self._spec_lock:
            return session_id in self._speculative

    def forget(self, session_id: str | None = None) -> None:
        """Drop the beliefs of one session (or all) from memory, as a restart would."""
        self._local.forget(session_id)
        with self._spec_lock:
            if session_id is None:
                self._speculative.clear()
            else:
                self._speculative.pop(session_id, None)
        for slot in list(self._slots):
            slot.submit("forget", (session_id,), urgent=True).result()

    def shutdown(self) -> None:
        with self._lock:
            slots, self._slots = self._slots, []
        for slot in slots:
            slot.stop()
