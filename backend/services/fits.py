"""Studies' pooled fits off the request path: a small bounded pool that coalesces.

A study's pooled model (:func:`backend.learning.pooled.fit_pooled`) takes about a
second for 8 annotators x 30 answers, more with more answers: run in a request,
it would hold a request worker that long, and a busy study would make the
dashboard's next load pay for a fresh fit. So every fit runs here, on
``workers`` processes of its own (0: one thread of this process, for tests and
small tools), and an answer to a study's session schedules its study's fits at
once (:func:`backend.services.studies.answer_stored`), so that the dashboard's
next load finds them ready, or running and nearly done.

- A fit is keyed by exactly what it is computed from (a study's answers), so the
  same answers are fitted once; its result goes into the runtime's study cache,
  under a second key too when asked so (``also``: a curve point that is the
  study's weights' own fit, :func:`backend.services.studies._curve_plan`).
- A request asking for a fit gets the running one's future, or the queued one
  (moved ahead and started at once), or its own fit ahead of every background
  one, on a worker of its own when the background fits take them all (at most
  one fit more than ``workers`` runs); it awaits it without holding the event
  loop.
- A study's weights go before its curve points: a background curve point
  starts only when no fit of its study's weights is queued or running, so the
  fit an answer started for the dashboard never shares the cores with the
  curve point of the same answers.
- A background fit of a newer answer set supersedes a queued (not yet started)
  background fit of the same study and kind, which nobody asked for: a burst of
  answers costs the fit running now and one more, never one per answer.
- The queue is bounded by the studies and kinds waiting, one fit each, plus the
  fits requests wait for.

Fits are deterministic (the study's seed), so which process or thread ran one
does not change its numbers. With Redis configured for sharing
(:mod:`backend.store.chains`), every fit made is also stored there under a digest
of its key, and a fit not cached here is looked for there before it is made: a
second server process reading the same study takes the first one's fit. (The
database sharing of belief chains has no table for fits; there each process
fits an answer set once itself.)
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import multiprocessing
import threading
import time
import zipfile
from collections.abc import Callable, Hashable, Sequence
from concurrent.futures import (
    BrokenExecutor,
    Executor,
    Future,
    ProcessPoolExecutor,
    ThreadPoolExecutor,
)
from dataclasses import dataclass, field
from functools import partial
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from backend import __version__
from backend.learning.config import LearnerConfig
from backend.learning.pooled import AnnotatorAnswers, PooledModel, fit_pooled, pooled_curve
from backend.lru import LruCache
from backend.services import metrics
from backend.services.workers import exit_with_parent
from backend.store.chains import ChainStore

log = logging.getLogger(__name__)

FitKind = Literal["pooled", "curve"]
"""A study's weights (every answer), or one point of its learning curve."""


@dataclass(frozen=True, eq=False)
class PooledFit:
    """One fit, as it crosses into a worker process: everything it is computed from.

    ``annotators`` for the study's weights (:func:`fit_pooled` with each annotator's
    own posterior), or ``upto`` for a curve point (:func:`pooled_curve`'s last point
    over these answers in time order). Deterministic from these fields alone.
    """

    kind: FitKind
    features: NDArray[np.float64]
    """(K, G) the study's shared candidates' features."""
    config: LearnerConfig
    seed: int
    mode: str
    annotators: tuple[AnnotatorAnswers, ...] = ()
    upto: tuple[tuple[str, int, int, int], ...] = ()
    """(annotator, a, b, choice code) in the order given: a curve point's answers."""

    @property
    def n_answers(self) -> int:
        """The informative answers the fit pools."""
        if self.kind == "curve":
            return len(self.upto)
        return sum(a.n for a in self.annotators)

    def run(self) -> PooledModel:
        if self.kind == "curve":
            return pooled_curve(
                self.features, self.upto, self.config, seed=self.seed, every=len(self.upto),
                mode=self.mode,
            )[-1]  # fmt: skip
        return fit_pooled(
            self.features, list(self.annotators), self.config, seed=self.seed, mode=self.mode
        )


def _warm() -> None:
    """Nothing: a worker that ran it has started and imported this module (the learning code)."""


def run_fit(fit: PooledFit) -> tuple[PooledModel, float]:
    """The fit's model and the CPU seconds it took (in the process that ran it)."""
    began = time.process_time()
    model = fit.run()
    return model, time.process_time() - began


def shared_key(key: Hashable) -> str:
    """The key a fit is shared under: a digest of its key (and of this code's version)."""
    return hashlib.sha256(repr((__version__, key)).encode()).hexdigest()


def model_bytes(model: PooledModel) -> bytes:
    """``model`` as an ``.npz`` of its arrays and a JSON of the rest (no pickles)."""
    names = sorted(model.individual)
    rest = {
        "reliability": model.reliability, "rationality": model.rationality,
        "lapse": model.lapse, "names": names, "n_answers": int(model.n_answers),
        "uninformed_groups": [int(g) for g in model.uninformed_groups],
        "n_annotators": int(model.n_annotators),
    }  # fmt: skip
    d = model.mean.shape[0]
    buf = io.BytesIO()
    np.savez(
        buf, mean=model.mean, std=model.std, weights=model.weights, samples=model.samples,
        individual=np.array([model.individual[n] for n in names], np.float64).reshape(-1, d),
        rest=np.frombuffer(json.dumps(rest).encode(), np.uint8),
    )  # fmt: skip
    return buf.getvalue()


def model_from_bytes(data: bytes) -> PooledModel:
    """The model :func:`model_bytes` wrote (``ValueError`` for anything else)."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            rest = json.loads(bytes(z["rest"]).decode())
            individual = z["individual"]
            return PooledModel(
                mean=z["mean"], std=z["std"], weights=z["weights"], samples=z["samples"],
                reliability={k: float(v) for k, v in rest["reliability"].items()},
                rationality={k: float(v) for k, v in rest["rationality"].items()},
                lapse={k: float(v) for k, v in rest["lapse"].items()},
                individual={n: individual[i] for i, n in enumerate(rest["names"])},
                n_answers=int(rest["n_answers"]),
                uninformed_groups=tuple(int(g) for g in rest["uninformed_groups"]),
                n_annotators=int(rest["n_annotators"]),
            )  # fmt: skip
    except (OSError, KeyError, TypeError, ValueError, zipfile.BadZipFile) as exc:
        raise ValueError(f"Not a stored pooled model: {exc}") from exc


@dataclass(eq=False)
class _Job:
    key: Hashable
    fit: PooledFit
    group: Hashable
    """(study id, kind[, condition]): a newer background job of a group supersedes a queued one."""
    wanted: bool
    """A request waits for it: it goes first and is never superseded."""
    future: Future[PooledModel] = field(default_factory=Future)
    began: float = 0.0
    retried: bool = False


@dataclass(frozen=True)
class FitState:
    """Where the fits of one process stand now."""

    running: int
    queued: int
    done: int
    """Fits finished since the process started."""
    refreshing: int = 0
    """Refreshes (reading a study's answers to schedule its fits) waiting or running."""


class FitPool:
    """Pooled fits on ``workers`` processes (0: one thread here), results kept in ``cache`` and,
    with a ``shared`` store, shared with other server processes."""

    def __init__(
        self, workers: int, cache: LruCache[Hashable, Any], shared: ChainStore | None = None
    ) -> None:
        self.workers = max(0, int(workers))
        self.cache = cache
        self.shared = shared
        self.shared_hits = 0
        """Fits taken from the shared store instead of being made here."""
        self._lock = threading.Lock()
        self._executor: Executor | None = None
        self._queue: list[_Job] = []
        self._running: dict[Hashable, _Job] = {}
        self._done = 0
        self._closed = False
        self._refreshing: set[Hashable] = set()
        self._refreshes = 0
        self._refresher: ThreadPoolExecutor | None = None

    # ------------------------------------------------------------------ asking
    def model(
        self,
        key: Hashable,
        fit: Callable[[], PooledFit],
        group: Hashable,
        also: Hashable | None = None,
    ) -> Future[PooledModel]:
        """The fit of ``key``: done when cached, else the running or queued one, else a new one
        ahead of the background fits (``fit()`` makes its inputs only then).

        ``also``: another key whose model this fit is (a curve point over exactly the
        answers of a study's weights): cached under it, that one is taken; else the fit of
        ``key`` is, and kept under ``also`` too when it ends.
        """
        return self._ask(key, fit, group, wanted=True, also=also)

    def schedule(
        self,
        key: Hashable,
        fit: Callable[[], PooledFit],
        group: Hashable,
        also: Hashable | None = None,
    ) -> Future[PooledModel]:
        """Fit ``key`` in the background unless it is cached, running or queued; a queued
        background fit of the same ``group`` (older answers nobody asked for) is dropped
        (its future cancelled). ``also`` as in :meth:`model`."""
        return self._ask(key, fit, group, wanted=False, also=also)

    def _ask(
        self,
        key: Hashable,
        fit: Callable[[], PooledFit],
        group: Hashable,
        *,
        wanted: bool,
        also: Hashable | None,
    ) -> Future[PooledModel]:
        if also is None:
            return self._ask_one(key, fit, group, wanted=wanted)
        kept = self.cache.get(also)
        if kept is not None:
            return _done(kept)
        future = self._ask_one(key, fit, group, wanted=wanted)
        future.add_done_callback(partial(self._keep, also))
        return future

    def _keep(self, key: Hashable, future: Future[PooledModel]) -> None:
        """Cache the model of ``future`` under ``key`` too, when it has one."""
        if not future.cancelled() and future.exception() is None:
            self.cache.put(key, future.result())

    def _ask_one(
        self, key: Hashable, fit: Callable[[], PooledFit], group: Hashable, *, wanted: bool
    ) -> Future[PooledModel]:
        with self._lock:
            job = self._find(key)
            promoted = job is not None and wanted and not job.wanted
            if job is not None and promoted:
                job.wanted = True
                self._queue.sort(key=_priority)
            cached = None if job is not None else self.cache.get(key)
            # (a fit is cached before it leaves ``_running``)
        if job is not None:
            if promoted:
                self._dispatch()  # a queued background fit asked for now starts on the spare
            return job.future
        if cached is not None:
            return _done(cached)
        stored = self._from_shared(key)
        if stored is not None:
            return _done(stored)
        job = _Job(key, fit(), group, wanted)  # its inputs are made outside the lock
        with self._lock:
            same = self._find(key)
            if same is not None:
                return same.future
            cached = self.cache.get(key)
            if cached is not None:
                return _done(cached)
            if self._closed:
                job.future.cancel()
                return job.future
            if not wanted:
                stale = [j for j in self._queue if j.group == group and not j.wanted]
                for old in stale:
                    self._queue.remove(old)
                    old.future.cancel()
            self._queue.append(job)
            self._queue.sort(key=_priority)
        self._dispatch()
        return job.future

    def refresh(self, group: Hashable, work: Callable[[], None]) -> None:
        """Run ``work`` (which reads a study's answers and schedules its fits) on this pool's
        background thread, unless a refresh of ``group`` is waiting there already: it will
        read the answers when it starts, the newest ones included."""
        with self._lock:
            if self._closed or group in self._refreshing:
                return
            self._refreshing.add(group)
            self._refreshes += 1
            if self._refresher is None:
                self._refresher = ThreadPoolExecutor(1, thread_name_prefix="study-refresh")
            refresher = self._refresher
        refresher.submit(self._refresh_once, group, work)

    def _refresh_once(self, group: Hashable, work: Callable[[], None]) -> None:
        with self._lock:
            self._refreshing.discard(group)  # from now on, a newer answer asks again
        try:
            work()
        except Exception:  # a background refresh has no request to fail: the next ask refits
            log.exception("Scheduling the fits of %r failed", group)
        finally:
            with self._lock:
                self._refreshes -= 1

    def ready(self, key: Hashable) -> bool:
        """Whether the fit of ``key`` is made: cached here, or shared by another process."""
        return self.cache.get(key) is not None or self._from_shared(key) is not None

    def _from_shared(self, key: Hashable) -> PooledModel | None:
        """The fit another process made and shared, kept here too; None when there is none."""
        if self.shared is None:
            return None
        data = self.shared.get(shared_key(key))
        if data is None:
            return None
        try:
            model = model_from_bytes(data)
        except ValueError:
            return None  # written by other code: fit it here
        self.cache.put(key, model)
        with self._lock:
            self.shared_hits += 1
        return model

    # ------------------------------------------------------------------ running
    def _find(self, key: Hashable) -> _Job | None:
        """The running or queued job of ``key`` (under the lock)."""
        return self._running.get(key) or next((j for j in self._queue if j.key == key), None)

    def _started(self) -> Executor:
        if self._executor is None:
            if self.workers == 0:
                self._executor = ThreadPoolExecutor(2, thread_name_prefix="study-fit")
            else:
                # Spawned, as the belief workers are: no copy of this process's threads or locks.
                # One more than the width, for a request's fit while background ones run (a
                # process is started only when no idle one is there).
                self._executor = ProcessPoolExecutor(
                    self.workers + 1,
                    mp_context=multiprocessing.get_context("spawn"),
                    initializer=exit_with_parent,
                )
                for _ in range(self.workers + 1):
                    # Every worker is started now, with the first fit, and loads the learning
                    # code: the spare one is ready when a request needs it (spawning takes seconds).
                    self._executor.submit(_warm)
        return self._executor

    def _dispatch(self) -> None:
        """Start queued jobs while there is room (:meth:`_startable`): a request never waits
        behind a background fit, at most one fit more than the width runs."""
        while True:
            with self._lock:
                if self._closed:
                    return
                job = self._startable()
                if job is None:
                    return
                self._queue.remove(job)
                if not job.future.running() and not job.future.set_running_or_notify_cancel():
                    continue  # cancelled while queued (a retried job is running already)
                self._running[job.key] = job
                job.began = time.monotonic()
                executor = self._started()
            try:
                inner = executor.submit(run_fit, job.fit)
            except RuntimeError as exc:  # shut down meanwhile, or its worker died
                if self._restarted(job, executor, exc):
                    continue
                self._finish(job, None, exc)
                return
            inner.add_done_callback(partial(self._collect, job, executor))

    def _startable(self) -> _Job | None:
        """The first queued job that may start now (under the lock): an asked-for one while
        fewer than the width and one run, a background one while fewer than the width run and,
        for a curve point, while no fit of its study's weights is queued or running (the
        weights first, then the curve, never both of a study competing for the cores)."""
        width = max(1, self.workers)
        weighing = {
            _study(j.group)
            for j in (*self._running.values(), *self._queue)
            if j.fit.kind == "pooled"
        }
        for job in self._queue:  # asked-for first, weights before curve points
            if len(self._running) >= width + job.wanted:
                continue
            if not job.wanted and job.fit.kind == "curve" and _study(job.group) in weighing:
                continue
            return job
        return None

    def _restarted(self, job: _Job, executor: Executor, exc: BaseException) -> bool:
        """After a worker process died (killed, out of memory), a new pool takes the job again,
        once; False when it already had its second try or the pool is closing."""
        if not isinstance(exc, BrokenExecutor):
            return False
        with self._lock:
            if self._executor is executor:
                self._executor = None  # the next dispatch starts a fresh pool
            if job.retried or self._closed:
                return False
            job.retried = True
            self._running.pop(job.key, None)
            self._queue.insert(0, job)
        log.warning("A study fit worker died; fitting %r again on a new one", job.key)
        return True

    def _collect(
        self, job: _Job, executor: Executor, inner: Future[tuple[PooledModel, float]]
    ) -> None:
        try:
            model, cpu = inner.result()
        except BaseException as exc:  # the asking request re-raises it
            if not self._restarted(job, executor, exc):
                self._finish(job, None, exc)
        else:
            self.cache.put(job.key, model)
            if self.shared is not None:
                self.shared.put(
                    shared_key(job.key), session_id="", n_answers=job.fit.n_answers,
                    data=model_bytes(model),
                )  # fmt: skip
            metrics.STUDY_FITS.inc(kind=job.fit.kind)
            metrics.STUDY_FIT_SECONDS.observe(time.monotonic() - job.began, kind=job.fit.kind)
            metrics.STUDY_FIT_CPU_SECONDS.inc(cpu, kind=job.fit.kind)
            self._finish(job, model, None)
        self._dispatch()

    def _finish(self, job: _Job, model: PooledModel | None, exc: BaseException | None) -> None:
        with self._lock:
            self._running.pop(job.key, None)
            self._done += exc is None
        if exc is None:
            job.future.set_result(model)  # type: ignore[arg-type]  # set when exc is None
        else:
            job.future.set_exception(exc)

    # ------------------------------------------------------------------ state
    def state(self) -> FitState:
        with self._lock:
            return FitState(
                running=len(self._running), queued=len(self._queue), done=self._done,
                refreshing=self._refreshes,
            )  # fmt: skip

    def busy(self, keys: Sequence[Hashable]) -> bool:
        """Whether any of ``keys`` is running or queued."""
        with self._lock:
            return any(k in self._running for k in keys) or any(j.key in keys for j in self._queue)

    def forget(self, predicate: Callable[[Hashable], bool]) -> None:
        """Drop queued background fits whose key ``predicate`` picks (a deleted study's)."""
        with self._lock:
            dropped = [j for j in self._queue if predicate(j.key) and not j.wanted]
            for job in dropped:
                self._queue.remove(job)
                job.future.cancel()

    def shutdown(self) -> None:
        with self._lock:
            self._closed = True
            queued, self._queue = self._queue, []
            executor, self._executor = self._executor, None
            refresher, self._refresher = self._refresher, None
        for job in queued:
            job.future.cancel()
        if refresher is not None:
            refresher.shutdown(wait=True, cancel_futures=True)
        if self.shared is not None:
            self.shared.close()
        if executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)


def _priority(job: _Job) -> tuple[bool, bool]:
    """Asked-for fits first, a study's weights before curve points; else in turn (a stable sort)."""
    return (not job.wanted, job.fit.kind == "curve")


def _study(group: Hashable) -> Hashable:
    """The study of a job's group, ``(study id, kind[, condition])``."""
    return group[0] if isinstance(group, tuple) and group else group


def _done(model: PooledModel) -> Future[PooledModel]:
    future: Future[PooledModel] = Future()
    future.set_result(model)
    return future
