"""Shared timing helpers for the benchmark scripts."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any


def median_seconds(fn: Callable[[], Any], repeat: int = 5, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def median_cpu_seconds(fn: Callable[[], Any], repeat: int = 5, warmup: int = 1) -> float:
    """Median CPU time of this process over ``repeat`` runs of ``fn()`` after ``warmup`` runs:
    on a shared machine, what the wall time of a quiet one approaches (all its threads count)."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def verdict(value: float, limit: float) -> str:
    """'ok' or 'OVER' against a target, for the printed lines."""
    return "ok" if value <= limit else "OVER"
