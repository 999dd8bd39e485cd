"""Speculation takes spare time only: it gives way, as it runs, to the steps asked for."""

from __future__ import annotations

import multiprocessing
import os
import queue
import threading
import time
from collections.abc import Callable
from functools import partial

import pytest

from backend.services.beliefs import (
    AHEAD,
    IN_SPARE_TIME,
    MAX_YIELDS,
    URGENT,
    YIELD_WAIT_S,
    BeliefPool,
    HeldBeliefs,
    Selection,
    Yielded,
    _Tasks,
    _yielding,
)
from tests.services.steps import session_step

LONG = session_step("a" * 32, 26)
"""A step nothing is held for: the worker replays 26 answers, a sampler run each."""

SHORT = session_step("b" * 32, 1)


def _note(done: list[str], name: str, _future: object) -> None:
    done.append(name)


def _fed(computing: object = None) -> tuple[_Tasks, queue.Queue[object]]:
    """A worker's tasks and the queue a thread feeds them from, as a worker process has them."""
    incoming: queue.Queue[object] = queue.Queue()
    tasks = _Tasks(queue.Queue(), computing=computing)
    threading.Thread(target=tasks.feed, args=(incoming,), daemon=True).start()
    return tasks, incoming


def _until(condition: Callable[[], object]) -> None:
    """Wait (at most 30 s) until ``condition()`` holds: the feeding thread has read what was put."""
    deadline = time.monotonic() + 30
    while not condition():
        assert time.monotonic() < deadline
        time.sleep(0.01)


@pytest.mark.slow
def test_a_step_asked_for_goes_before_the_speculation_running_which_then_resumes() -> None:
    pool = BeliefPool(1)
    try:
        pool.start()
        slot = pool._slot(LONG.session_id)
        assert slot is not None and slot is pool._slot(SHORT.session_id)
        done: list[str] = []
        ahead = slot.submit("step", (LONG,), tier=AHEAD)
        ahead.add_done_callback(partial(_note, done, "speculation"))
        time.sleep(0.5)  # the replay runs now: a second or more
        asked = slot.submit("step", (SHORT,), tier=URGENT)
        asked.add_done_callback(partial(_note, done, "asked"))
        assert asked.result(timeout=120) == HeldBeliefs().run(SHORT)
        # The speculation gave way, went back to the queue and ran again to the same result.
        assert ahead.result(timeout=120) == HeldBeliefs().run(LONG)
        assert done == ["asked", "speculation"]
    finally:
        pool.shutdown()


@pytest.mark.slow
def test_speculation_dropped_while_it_runs_stops_there() -> None:
    pool = BeliefPool(1)
    try:
        pool.start()
        slot = pool._slot(LONG.session_id)
        assert slot is not None
        ahead = slot.submit("step", (LONG,), tier=AHEAD)
        time.sleep(0.5)
        slot.drop([ahead])  # answered otherwise: nobody will ask for it
        assert ahead.result(timeout=120) is None
    finally:
        pool.shutdown()


def test_speculation_waits_while_another_worker_computes_a_step_asked_for() -> None:
    tasks = _Tasks(queue.Queue())
    urgent = multiprocessing.get_context("spawn").Value("i", 1)
    pause = _yielding(tasks, urgent)
    threading.Timer(0.2, lambda: setattr(urgent, "value", 0)).start()
    t0 = time.monotonic()
    pause()  # waits for the other worker's step
    assert 0.15 <= time.monotonic() - t0 < 10 * YIELD_WAIT_S
    pause()  # nothing asked for any more: on at once

    # A step asked for in its own worker: the speculation stops, to run again later.
    tasks._urgent.append((7, "step", ()))
    with pytest.raises(Yielded):
        pause()


def test_speculation_whose_answer_came_runs_on_even_while_other_steps_are_asked_for() -> None:
    tasks, incoming = _fed()
    incoming.put((4, "step", (), AHEAD))
    got = tasks.next()
    assert got is not None and got[1]  # the speculative task 4 runs
    incoming.put((0, "promote", [4], URGENT))  # its answer came
    _until(tasks.asked_for)
    urgent = multiprocessing.get_context("spawn").Value("i", 3)  # itself among them
    t0 = time.monotonic()
    _yielding(tasks, urgent)()
    assert time.monotonic() - t0 < YIELD_WAIT_S  # it did not wait for itself
    incoming.put(None)


def test_speculation_stopped_again_and_again_is_given_up() -> None:
    results: queue.Queue[tuple[int, bool, object]] = queue.Queue()
    tasks = _Tasks(results)
    tasks._speculative[9] = (9, "step", ())
    for _ in range(MAX_YIELDS):
        got = tasks.next()
        assert got is not None and got[0][0] == 9 and got[1]
        tasks._urgent.append((10, "step", ()))  # a step asked for comes
        with pytest.raises(Yielded):
            tasks.may_go_on()
        tasks.requeue(got[0])
        assert tasks.next() == ((10, "step", ()), False)  # the urgent one first
    # Its answer's step will be computed when it comes: speculation gave it up.
    assert results.get(timeout=5) == (9, True, None)
    assert not tasks._speculative and not tasks._yields


def test_speculation_whose_answer_comes_as_it_stops_runs_next_as_asked_for() -> None:
    tasks, incoming = _fed()
    incoming.put((4, "step", (), AHEAD))
    incoming.put((5, "step", (), AHEAD))
    got = tasks.next()
    assert got is not None and got[0][0] == 4
    tasks._urgent.append((6, "step", ()))  # a step asked for: task 4 stops ...
    with pytest.raises(Yielded):
        tasks.may_go_on()
    incoming.put((0, "promote", [4], URGENT))  # ... and its own answer comes just then
    _until(tasks.asked_for)
    tasks.requeue(got[0])
    assert [tasks.next(), tasks.next(), tasks.next()] == [
        ((6, "step", ()), False),
        ((4, "step", ()), False),  # asked for now, before the rest of the speculation
        ((5, "step", ()), True),
    ]
    incoming.put(None)


def test_speculation_asked_for_as_it_runs_counts_as_a_step_asked_for_until_it_ends() -> None:
    computing = multiprocessing.get_context("spawn").Value("i", 0)
    tasks, incoming = _fed(computing)
    incoming.put((4, "step", (), AHEAD))
    assert tasks.next() == ((4, "step", ()), True)
    incoming.put((0, "promote", [4], URGENT))
    incoming.put((0, "promote", [4], URGENT))  # asked twice (two requests): counted once
    _until(tasks.asked_for)
    time.sleep(0.05)
    assert computing.value == 1  # other workers' speculation gives way to it now
    incoming.put((5, "step", (), AHEAD))
    assert tasks.next() == ((5, "step", ()), True)  # task 4 ended
    assert computing.value == 0
    incoming.put(None)


@pytest.mark.slow
def test_belief_workers_run_below_the_servers_cpu_priority_as_configured() -> None:
    from backend.config import Settings

    assert Settings().belief_worker_nice == 10  # the default a server starts its workers with
    own = os.getpriority(os.PRIO_PROCESS, 0)
    pool = BeliefPool(1, nice=7)
    try:
        pool.start()
        slot = pool._slot(SHORT.session_id)
        assert slot is not None and slot.process.pid is not None
        assert os.getpriority(os.PRIO_PROCESS, slot.process.pid) == min(own + 7, 19)
        assert pool.step(SHORT) == HeldBeliefs().run(SHORT)
    finally:
        pool.shutdown()


def test_speculation_in_spare_time_runs_after_every_queued_speculation() -> None:
    tasks, incoming = _fed()
    incoming.put((4, "step", (), IN_SPARE_TIME))  # "equal" of one pair ...
    incoming.put((5, "step", (), AHEAD))  # ... and a side of the next one, sent after it
    incoming.put((6, "step", (), URGENT))
    _until(lambda: len(tasks._spare) + len(tasks._speculative) + len(tasks._urgent) >= 3)
    assert [tasks.next(), tasks.next(), tasks.next()] == [
        ((6, "step", ()), False),
        ((5, "step", ()), True),
        ((4, "step", ()), True),
    ]
    incoming.put(None)


def test_speculation_in_spare_time_gives_way_to_other_speculation_and_waits_for_it() -> None:
    tasks, incoming = _fed()
    incoming.put((4, "step", (), IN_SPARE_TIME))
    got = tasks.next()
    assert got == ((4, "step", ()), True)
    tasks.may_go_on()  # nothing else to do: it runs on
    incoming.put((5, "step", (), AHEAD))  # a new pair's side comes
    _until(lambda: tasks._speculative)
    with pytest.raises(Yielded):
        tasks.may_go_on()
    tasks.requeue(got[0])
    assert [tasks.next(), tasks.next()] == [((5, "step", ()), True), ((4, "step", ()), True)]
    tasks.may_go_on()  # the speculation in spare time does not give way to itself
    incoming.put(None)


def test_plain_speculation_does_not_give_way_to_other_speculation() -> None:
    tasks = _Tasks(queue.Queue())
    tasks._speculative[4] = (4, "step", ())
    assert tasks.next() == ((4, "step", ()), True)
    tasks._speculative[5] = (5, "step", ())
    tasks.may_go_on()  # first come, first served among the sides


@pytest.mark.slow
def test_about_equal_is_worked_out_ahead_in_spare_time_and_answers_from_there() -> None:
    from backend.services import metrics

    before = session_step("c" * 32, 4)
    pair = (1, 7)
    select = Selection.of("mutual_information", [*before.select.asked, pair], 5)
    answered = before.then((*pair, "equal"), select)
    pool = BeliefPool(1)
    try:
        pool.start()
        pool.speculate(before, pair, select)
        ahead = pool._speculative[before.session_id]
        assert len(ahead) == 4  # a, b, skip and, in spare time, "equal"
        ahead[answered.key].result(timeout=120)  # worked out before the answer comes
        hits = metrics.SPECULATION_HITS.value()
        assert pool.step(answered) == HeldBeliefs().run(answered)
        assert metrics.SPECULATION_HITS.value() == hits + 1
    finally:
        pool.shutdown()
