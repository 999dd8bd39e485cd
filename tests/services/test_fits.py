"""The fit pool: one fit per answer set, a request's fit first, older background fits dropped."""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Hashable
from concurrent.futures import Future
from typing import Any

import numpy as np
import pytest

from backend.learning.pooled import PooledModel
from backend.lru import LruCache
from backend.services.fits import FitPool, PooledFit, model_bytes, model_from_bytes


def _order(futures: dict[str, Future[PooledModel]]) -> tuple[list[str], threading.Event]:
    """The names of ``futures`` in the order they finish, and an event set when all have."""
    finished: list[str] = []
    all_done = threading.Event()

    def note(name: str) -> None:
        finished.append(name)
        if len(finished) == len(futures):
            all_done.set()

    for name, future in futures.items():
        future.add_done_callback(lambda _f, name=name: note(name))
    return finished, all_done


def test_a_request_goes_before_background_fits_and_a_newer_one_supersedes_a_queued_one(
    pooled_fit_of: Callable[..., PooledFit],
) -> None:
    cache: LruCache[Hashable, Any] = LruCache(16)
    pool = FitPool(0, cache)
    try:
        busy = pool.schedule(("busy",), lambda: pooled_fit_of(8, 30), ("busy",))
        older = pool.schedule(("s", 1), lambda: pooled_fit_of(2, 3, seed=1), ("study", "pooled"))
        assert pool.state().queued == 1  # the pool's one background fit runs: ``busy``
        newer = pool.schedule(("s", 2), lambda: pooled_fit_of(2, 4, seed=2), ("study", "pooled"))
        assert older.cancelled() and pool.state().queued == 1
        other = pool.schedule(("t", 1), lambda: pooled_fit_of(2, 3, seed=3), ("other", "pooled"))
        # A request's fit does not wait behind the background one: it starts beside it.
        asked = pool.model(("u", 1), lambda: pooled_fit_of(2, 2, seed=4), ("third", "pooled"))
        assert (asked.running() or asked.done()) and not busy.done()
        # Asking for a queued background fit takes that fit (and moves it ahead), no second one.
        assert (
            pool.model(("t", 1), lambda: pooled_fit_of(2, 3, seed=3), ("other", "pooled")) is other
        )
        finished, all_done = _order({"busy": busy, "newer": newer, "other": other, "asked": asked})
        assert all_done.wait(300)
        assert finished[-1] == "newer"  # background, and behind everything asked
        assert finished.index("asked") < finished.index("other")  # asked ones in turn
        assert pool.state().done == 4
        # The same numbers as the fit run here, and kept: asking again fits nothing.
        direct = pooled_fit_of(2, 4, seed=2).run()
        np.testing.assert_array_equal(newer.result().mean, direct.mean)
        again = pool.model(("s", 2), lambda: pooled_fit_of(2, 4, seed=2), ("study", "pooled"))
        assert again.done() and again.result() is newer.result() and pool.state().done == 4
    finally:
        pool.shutdown()


def test_a_refresh_waiting_already_is_not_queued_twice() -> None:
    pool = FitPool(0, LruCache(4))
    started, gate, runs = threading.Event(), threading.Event(), []
    last = threading.Event()

    def refresh(n: int) -> None:
        started.set()
        gate.wait(60)
        runs.append(n)
        if n == 4:
            last.set()

    try:
        pool.refresh("study", lambda: refresh(1))  # running: waits at the gate
        assert started.wait(60)
        pool.refresh("study", lambda: refresh(2))  # waits behind it
        pool.refresh("study", lambda: refresh(3))  # the waiting one will read the newest answers
        gate.set()
        deadline = time.monotonic() + 60
        while len(runs) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        pool.refresh("study", lambda: refresh(4))  # after the second ended: queued anew
        assert last.wait(60)
    finally:
        pool.shutdown()
    assert runs == [1, 2, 4]


def test_a_model_stored_for_other_processes_reads_back_exactly(
    pooled_fit_of: Callable[..., PooledFit],
) -> None:
    model = pooled_fit_of(3, 4, seed=5).run()
    back = model_from_bytes(model_bytes(model))
    for name in ("mean", "std", "weights", "samples"):
        np.testing.assert_array_equal(getattr(back, name), getattr(model, name))
    assert set(back.individual) == set(model.individual)
    for who, mean in model.individual.items():
        np.testing.assert_array_equal(back.individual[who], mean)
    assert (back.reliability, back.rationality, back.lapse) == (
        model.reliability, model.rationality, model.lapse)  # fmt: skip
    assert (back.n_answers, back.uninformed_groups, back.n_annotators) == (
        model.n_answers, model.uninformed_groups, model.n_annotators)  # fmt: skip
    with pytest.raises(ValueError, match="Not a stored pooled model"):
        model_from_bytes(b"something else")


@pytest.mark.slow  # two processes spawned and a fit of 120 answers made twice
def test_a_fit_whose_worker_process_dies_is_made_again_on_a_new_one(
    pooled_fit_of: Callable[..., PooledFit],
) -> None:
    pool = FitPool(1, LruCache(4))
    others = {p.pid for p in multiprocessing.active_children()}  # other tests' workers
    try:
        warm = pool.model(("warm",), lambda: pooled_fit_of(2, 2), ("warm",))
        warm.result(timeout=300)  # the worker process is up
        workers = [p for p in multiprocessing.active_children() if p.pid not in others]
        assert len(workers) == 2  # the pool's: its width and the spare
        fit = pool.model(("killed",), lambda: pooled_fit_of(6, 20, seed=7), ("killed",))
        time.sleep(0.2)
        for worker in workers:  # the one fitting among them
            os.kill(worker.pid, signal.SIGKILL)  # type: ignore[arg-type]  # started: has a pid
        model = fit.result(timeout=300)
        np.testing.assert_array_equal(model.mean, pooled_fit_of(6, 20, seed=7).run().mean)
    finally:
        pool.shutdown()


def _curve_point(fit: PooledFit) -> PooledFit:
    """The curve point over ``fit``'s answers (annotator by annotator, as if in that order)."""
    upto = tuple(
        (a.name, int(pair[0]), int(pair[1]), int(choice))
        for a in fit.annotators
        for pair, choice in zip(a.pairs, a.choices, strict=True)
    )
    return dataclasses.replace(fit, kind="curve", annotators=(), upto=upto)


def _workers_up(pool: FitPool, pooled_fit_of: Callable[..., PooledFit]) -> None:
    """Wait until the pool's worker processes are started (spawning takes seconds)."""
    pool.model(("warm",), lambda: pooled_fit_of(2, 2), ("warm", "pooled")).result(timeout=300)


@pytest.mark.slow  # two worker processes spawned; a fit of 400 answers
def test_a_queued_background_fit_asked_for_starts_at_once_on_the_spare_worker(
    pooled_fit_of: Callable[..., PooledFit],
) -> None:
    pool = FitPool(1, LruCache(8))
    try:
        _workers_up(pool, pooled_fit_of)
        # The one background worker is taken (say, the curve point of the answer before).
        busy = pool.schedule(("busy",), lambda: pooled_fit_of(10, 40), ("busy", "pooled"))
        queued = pool.schedule(("s", 1), lambda: pooled_fit_of(3, 4, seed=1), ("s", "pooled"))
        assert busy.running() and not queued.running()
        assert (pool.state().running, pool.state().queued) == (1, 1)
        # The dashboard asks for it: that very fit starts now, on the spare, not behind ``busy``.
        asked = pool.model(("s", 1), lambda: pooled_fit_of(3, 4, seed=1), ("s", "pooled"))
        assert asked is queued and asked.running()
        assert (pool.state().running, pool.state().queued) == (2, 0)
        model = asked.result(timeout=300)
        assert not busy.done()  # a fit of 12 answers beside one of 400
        np.testing.assert_array_equal(model.mean, pooled_fit_of(3, 4, seed=1).run().mean)
        busy.result(timeout=300)
        assert pool.state().done == 3
    finally:
        pool.shutdown()


@pytest.mark.slow  # three worker processes spawned; a fit of 240 answers
def test_a_studys_curve_point_starts_only_after_its_weights_fit(
    pooled_fit_of: Callable[..., PooledFit],
) -> None:
    pool = FitPool(2, LruCache(8))
    try:
        _workers_up(pool, pooled_fit_of)
        weights = pool.schedule(("pooled", "s"), lambda: pooled_fit_of(8, 30), ("s", "pooled"))
        curve_fit = _curve_point(pooled_fit_of(2, 4, seed=2))
        curve = pool.schedule(("curve", "s"), lambda: curve_fit, ("s", "curve", "default"))
        other_fit = _curve_point(pooled_fit_of(2, 4, seed=3))
        other = pool.schedule(("curve", "t"), lambda: other_fit, ("t", "curve", "default"))
        # Two background workers: the second goes to another study's curve point, not to the
        # curve point of the study whose weights are being fitted.
        assert weights.running() and other.running() and not curve.running()
        other.result(timeout=300)
        assert not weights.done() and not curve.running()  # a worker idles rather than compete
        assert (pool.state().running, pool.state().queued) == (1, 1)
        finished, all_done = _order({"weights": weights, "curve": curve})
        assert all_done.wait(300)
        assert finished == ["weights", "curve"]
        np.testing.assert_array_equal(curve.result().mean, curve_fit.run().mean)
        # Asked for by a request, a curve point does not wait: it starts beside the weights.
        again = pool.schedule(
            ("pooled", "s", 2), lambda: pooled_fit_of(8, 30, seed=4), ("s", "pooled")
        )
        asked = pool.model(("curve", "s", 2), lambda: other_fit, ("s", "curve", "default"))
        assert again.running() and asked.running()
        again.result(timeout=300)
        asked.result(timeout=300)
    finally:
        pool.shutdown()
