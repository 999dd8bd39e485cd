"""The host's belief workers count the steps asked for they compute in one shared file."""

from __future__ import annotations

import multiprocessing
import os
import queue
import signal
import time
from pathlib import Path

import pytest

from backend.services.beliefs import YIELD_WAIT_S, _Tasks, _yielding
from backend.services.urgency import SLOTS, HostCounts


def _count(path: str, n: int, ready: object, hold: object) -> None:
    slot = HostCounts(path).claim()
    with slot.get_lock():
        slot.value += n
    ready.set()  # type: ignore[attr-defined]
    hold.wait(30)  # type: ignore[attr-defined]
    slot.release()


def _other_process(path: Path, n: int) -> tuple[multiprocessing.process.BaseProcess, object]:
    ctx = multiprocessing.get_context("spawn")
    ready, hold = ctx.Event(), ctx.Event()
    child = ctx.Process(target=_count, args=(str(path), n, ready, hold), daemon=True)
    child.start()
    assert ready.wait(60)
    return child, hold


def test_a_count_made_in_another_process_is_the_hosts_until_it_is_released(tmp_path: Path) -> None:
    path = tmp_path / "urgent"
    child, hold = _other_process(path, 2)
    counts = HostCounts(path)
    assert counts.value == 2
    hold.set()  # type: ignore[attr-defined]
    child.join(30)
    assert counts.value == 0


def test_the_count_of_a_process_killed_mid_step_counts_no_more_and_its_slot_is_taken_again(
    tmp_path: Path,
) -> None:
    path = tmp_path / "urgent"
    child, _hold = _other_process(path, 1)
    counts = HostCounts(path)
    assert counts.value == 1
    assert child.pid is not None
    os.kill(child.pid, signal.SIGKILL)
    child.join(30)
    assert counts.value == 0
    again = counts.claim()
    assert again.index == 0 and again.value == 0  # the dead process's slot, its count cleared


def test_speculation_waits_while_a_worker_of_another_process_computes_a_step_asked_for(
    tmp_path: Path,
) -> None:
    path = tmp_path / "urgent"
    child, hold = _other_process(path, 1)
    pause = _yielding(_Tasks(queue.Queue()), HostCounts(path))
    t0 = time.monotonic()
    pause()
    assert time.monotonic() - t0 >= YIELD_WAIT_S * 0.9  # waited, at most YIELD_WAIT_S
    hold.set()  # type: ignore[attr-defined]
    child.join(30)
    t0 = time.monotonic()
    pause()
    assert time.monotonic() - t0 < YIELD_WAIT_S / 2  # nothing asked for: no wait


def test_a_full_file_says_so(tmp_path: Path) -> None:
    counts = HostCounts(tmp_path / "urgent")
    slots = [counts.claim() for _ in range(SLOTS)]
    with pytest.raises(RuntimeError, match=f"fill all {SLOTS} slots"):
        counts.claim()
    slots[5].release()
    assert counts.claim().index == 5
