"""Belief steps in worker processes equal the same steps in-process, held or replayed."""

from __future__ import annotations

import numpy as np
import pytest

from backend.services.beliefs import BeliefPool

GROUPS = ["tree", "water", "road"]


@pytest.mark.slow
def test_a_worker_process_gives_what_the_calling_thread_gives() -> None:
    features = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.3, 0.3, 0.4]])
    answers = [(0, 1, "a"), (2, 1, "a"), (0, 3, "equal"), (1, 2, "skip")]
    select = {
        "acquisition": "mutual_information",
        "asked": [[0, 1], [1, 2], [0, 3], [1, 2]],
        "index": 4,
    }
    local, pooled = BeliefPool(0), BeliefPool(1)
    try:
        pooled.start()
        sid = "0123456789abcdef0123456789abcdef"
        steps = []
        for pool in (local, pooled):
            for n in range(len(answers) + 1):  # one answer at a time, as a session goes
                held = pool.step(
                    sid, features, answers[:n], seed=4, group_names=GROUPS, select=select
                )
            steps.append(held)
        pooled.forget()  # as after a restart: the worker replays every answer
        steps.append(pooled.step(sid, features, answers, seed=4, group_names=GROUPS, select=select))
        assert steps[0] == steps[1] == steps[2]
        assert steps[0].summary["n_answers"] == 4
        assert steps[0].pair is not None and sorted(steps[0].pair) not in select["asked"]
        assert steps[0].summary["mean"]["tree"] > steps[0].summary["mean"]["water"]
    finally:
        pooled.shutdown()
