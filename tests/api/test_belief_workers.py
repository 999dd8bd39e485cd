"""Belief steps in worker processes equal the same steps in-process, held or replayed."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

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


@pytest.mark.slow
def test_a_speculated_step_is_the_step() -> None:
    features = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.3, 0.3, 0.4]])
    answers = [(0, 1, "a")]
    asked = [[0, 1], [1, 2]]
    local, pooled = BeliefPool(0), BeliefPool(1)
    sid = "fedcba9876543210fedcba9876543210"
    try:
        pooled.start()
        pooled.step(sid, features, answers, seed=2, group_names=GROUPS)
        pooled.speculate(sid, features, answers, seed=2, group_names=GROUPS, pair=(1, 2),
                         acquisition="mutual_information", asked=asked, index=1)  # fmt: skip
        assert pooled.is_speculating(sid)
        select = {"acquisition": "mutual_information", "asked": asked, "index": 2}
        got = pooled.step(
            sid, features, [*answers, (1, 2, "b")], seed=2, group_names=GROUPS, select=select
        )
        assert not pooled.is_speculating(sid)  # the other branches are dropped
        want = local.step(
            sid, features, [*answers, (1, 2, "b")], seed=2, group_names=GROUPS, select=select
        )
        assert got == want
    finally:
        pooled.shutdown()


@pytest.mark.slow
def test_labelling_through_worker_processes_gives_the_in_process_weights(
    tmp_path: Path, label: Callable[..., list[Any]]
) -> None:
    """The whole answer path with speculation on, against the same answers computed in-process."""
    from fastapi.testclient import TestClient

    from backend.api.main import create_app
    from backend.config import Settings

    settings = Settings(data_dir=tmp_path, admin_token="t", demo_size=64, demo_seed=1, belief_workers=1,
                        log_requests=False)  # fmt: skip
    with TestClient(create_app(settings)) as c:
        scene = c.get("/api/scenes").json()[0]["id"]
        s = c.post("/api/sessions", json={"scene_id": scene, "annotator": "w", "mode": "traversability",
                                          "start": [4.5, 4.5], "goal": [59.5, 59.5], "n_candidates": 5}).json()  # fmt: skip
        h = {"X-Session-Token": s["token"]}
        replies = label(c, s, ["a", "equal", "b", "skip", "a"])
        undone = c.delete(f"/api/sessions/{s['id']}/answers/last", headers=h).json()
        assert undone["weights"] == replies[-2]["weights"]
        runtime = c.app.state.runtime  # type: ignore[attr-defined]
        assert runtime.beliefs.workers == 1
    # The same stored answers, replayed in this process from the database.
    with TestClient(create_app(settings.model_copy(update={"belief_workers": 0}))) as c:
        w = c.get(f"/api/sessions/{s['id']}/weights").json()
        assert w == replies[-2]["weights"]
        export = c.get(
            f"/api/sessions/{s['id']}/export", headers={"Authorization": "Bearer t"}
        ).json()
        assert [a["weights"] for a in export["answers"]] == [r["weights"] for r in replies[:-1]]
