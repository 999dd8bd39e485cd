"""Belief steps in worker processes equal the same steps in-process, held or replayed."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from backend.services.beliefs import BeliefPool, BeliefStep, Selection

GROUPS = ("tree", "water", "road")
FEATURES = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.3, 0.3, 0.4]])


def _step(sid: str, answers: list[tuple[int, int, str]], select: Selection | None) -> BeliefStep:
    return BeliefStep(
        session_id=sid, features=FEATURES, answers=tuple(answers), seed=4, group_names=GROUPS,
        select=select,
    )  # fmt: skip


@pytest.mark.slow
def test_a_worker_process_gives_what_the_calling_thread_gives() -> None:
    answers = [(0, 1, "a"), (2, 1, "a"), (0, 3, "equal"), (1, 2, "skip")]
    select = Selection.of("mutual_information", [[0, 1], [1, 2], [0, 3], [1, 2]], 4)
    local, pooled = BeliefPool(0), BeliefPool(1)
    try:
        pooled.start()
        sid = "0123456789abcdef0123456789abcdef"
        steps = []
        for pool in (local, pooled):
            for n in range(len(answers) + 1):  # one answer at a time, as a session goes
                held = pool.step(_step(sid, answers[:n], select))
            steps.append(held)
        pooled.forget()  # as after a restart: the worker replays every answer
        steps.append(pooled.step(_step(sid, answers, select)))
        assert steps[0] == steps[1] == steps[2]
        assert steps[0].summary["n_answers"] == 4
        assert steps[0].pair is not None and tuple(sorted(steps[0].pair)) not in select.asked
        assert steps[0].summary["mean"]["tree"] > steps[0].summary["mean"]["water"]
    finally:
        pooled.shutdown()


@pytest.mark.slow
def test_a_speculated_step_is_the_step() -> None:
    answers = [(0, 1, "a")]
    local, pooled = BeliefPool(0), BeliefPool(1)
    sid = "fedcba9876543210fedcba9876543210"
    try:
        pooled.start()
        pooled.step(_step(sid, answers, None))
        select = Selection.of("mutual_information", [[0, 1], [1, 2]], 2)
        pooled.speculate(_step(sid, answers, None), (1, 2), select)
        assert pooled.is_speculating(sid)
        got = pooled.step(_step(sid, [*answers, (1, 2, "b")], select))
        assert not pooled.is_speculating(sid)  # the other branches are dropped
        want = local.step(_step(sid, [*answers, (1, 2, "b")], select))
        assert got == want
    finally:
        pooled.shutdown()


@pytest.mark.slow
def test_labelling_through_worker_processes_gives_the_in_process_weights(
    tmp_path: Path,
    label: Callable[..., list[Any]],
    as_answer_weights: Callable[[dict[str, Any]], dict[str, Any]],
) -> None:
    """The whole answer path with speculation on, against the same answers computed in-process."""
    from fastapi.testclient import TestClient

    from backend.app import create_app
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
        assert as_answer_weights(w) == replies[-2]["weights"]
        export = c.get(
            f"/api/sessions/{s['id']}/export", headers={"Authorization": "Bearer t"}
        ).json()
        assert [a["weights"] for a in export["answers"]] == [r["weights"] for r in replies[:-1]]
