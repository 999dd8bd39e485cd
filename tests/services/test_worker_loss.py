"""A belief worker that ends (killed, out of memory) costs no request: another takes its work."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from backend.services import metrics
from backend.services.beliefs import URGENT, BeliefPool, HeldBeliefs, Selection, WorkerLost
from backend.services.urgency import HostCounts
from tests.services.steps import PAIRS, session_step

LONG = session_step("c" * 32, 26)
"""A step nothing is held for: the worker replays 26 answers, a sampler run each (a second or more)."""


def _kill(pool: BeliefPool, session_id: str) -> int:
    slot = pool._slot(session_id)
    assert slot is not None
    pid = slot.process.pid
    assert pid is not None
    os.kill(pid, signal.SIGKILL)
    return pid


def _pid(pool: BeliefPool, session_id: str) -> int | None:
    slot = pool._slot(session_id)
    assert slot is not None
    return slot.process.pid


def _wait_lost(pool: BeliefPool, session_id: str) -> None:
    slot = pool._slots[int(session_id[:8], 16) % pool.workers]
    deadline = time.monotonic() + 30
    while not slot.lost:
        assert time.monotonic() < deadline, "the pool never saw its worker end"
        time.sleep(0.05)


@pytest.mark.slow
def test_a_step_whose_worker_is_killed_mid_step_is_computed_by_a_new_worker() -> None:
    pool = BeliefPool(1)
    try:
        pool.start()
        restarts = metrics.BELIEF_WORKER_RESTARTS.value()
        out: list[object] = []
        asking = threading.Thread(target=lambda: out.append(pool.step(LONG)))
        asking.start()
        time.sleep(0.4)  # the replay runs now
        assert asking.is_alive(), "the step ended before the worker could be killed"
        killed = _kill(pool, LONG.session_id)
        asking.join(timeout=120)
        assert not asking.is_alive()
        # The request waiting for the step has its answer, the one any worker computes.
        assert out == [HeldBeliefs().run(LONG)]
        assert _pid(pool, LONG.session_id) != killed
        assert metrics.BELIEF_WORKER_RESTARTS.value() == restarts + 1
        # The killed worker's count (1, mid-step) counts no more: it would hold every
        # speculation of the host back for good.
        assert HostCounts(pool.counts_path).value == 0
    finally:
        pool.shutdown()


@pytest.mark.slow
def test_speculation_lost_with_its_worker_is_computed_when_its_answer_comes() -> None:
    pool = BeliefPool(1)
    try:
        pool.start()
        before = session_step("d" * 32, 25)
        pair = PAIRS[25]
        select = Selection.of("mutual_information", [*(a[:2] for a in before.answers), pair], 26)
        pool.speculate(before, pair, select)
        time.sleep(0.3)
        _kill(pool, before.session_id)
        _wait_lost(pool, before.session_id)
        answered = before.then((pair[0], pair[1], "a"), select)
        assert pool.step(answered) == HeldBeliefs().run(answered)
    finally:
        pool.shutdown()


@pytest.mark.slow
def test_a_lost_worker_fails_what_waited_for_it_and_takes_no_more() -> None:
    pool = BeliefPool(1)
    try:
        pool.start()
        slot = pool._slot(LONG.session_id)
        assert slot is not None
        waiting = slot.submit("step", (LONG,), tier=URGENT)
        time.sleep(0.3)
        _kill(pool, LONG.session_id)
        with pytest.raises(WorkerLost, match="ended with code -9"):
            waiting.result(timeout=30)
        with pytest.raises(WorkerLost):
            slot.submit("step", (LONG,), tier=URGENT).result(timeout=5)
        pool.forget(LONG.session_id)  # starts the new worker; nothing is held there
        assert pool._slot(LONG.session_id) is not slot
    finally:
        pool.shutdown()
