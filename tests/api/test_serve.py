"""A real ``stealthnav serve``: label a session, restart on the same data dir, find it all again."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Served:
    """One ``stealthnav serve`` process over ``data_dir``; its output goes to ``log``."""

    def __init__(self, data_dir: Path, log: Path) -> None:
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {**os.environ, "STEALTHNAV_DEMO_SIZE": "64", "STEALTHNAV_DEMO_SEED": "1",
               "PYTHONUNBUFFERED": "1"}  # fmt: skip
        for key in ("STEALTHNAV_ADMIN_TOKEN", "DATABASE_URL", "STEALTHNAV_DATA_DIR"):
            env.pop(key, None)
        self.log = log
        self._out = log.open("wb")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "backend.cli", "serve", "--host", "127.0.0.1",
             "--port", str(self.port), "--data-dir", str(data_dir),
             "--viewer-port", str(_free_port())],
            cwd=ROOT, env=env, stdout=self._out, stderr=subprocess.STDOUT,
        )  # fmt: skip
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            assert self.process.poll() is None, self.log.read_text()
            try:
                if httpx.get(f"{self.url}/api/health", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.2)
        self.stop()
        raise AssertionError(f"serve did not answer within 120 s:\n{self.log.read_text()}")

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self._out.close()


def _token_printed(log: Path) -> str | None:
    m = re.search(r"admin token \(kept in .*?\): (\S+)", log.read_text())
    return m.group(1) if m else None


@pytest.mark.slow
def test_a_labelled_session_survives_a_restart(
    tmp_path: Path, label: Callable[..., list[Any]]
) -> None:
    data = tmp_path / "data"
    first = Served(data, tmp_path / "first.log")
    try:
        admin = _token_printed(first.log)
        assert admin, first.log.read_text()
        with httpx.Client(base_url=first.url, timeout=60) as c:
            scene = c.get("/api/scenes").json()
            assert len(scene) == 1 and scene[0]["width"] == 64
            s = c.post("/api/sessions", json={
                "scene_id": scene[0]["id"], "annotator": "restart", "mode": "traversability",
                "start": [4.5, 4.5], "goal": [59.5, 59.5], "n_candidates": 5, "seed": 2,
            }).json()  # fmt: skip
            label(c, s, ["a", "b", "equal"])
            weights = c.get(f"/api/sessions/{s['id']}/weights").json()
            pending = c.get(f"/api/sessions/{s['id']}/query").json()
            export = c.get(
                f"/api/sessions/{s['id']}/export", headers={"Authorization": f"Bearer {admin}"}
            ).json()
    finally:
        first.stop()
    # One JSON object a line (uvicorn's lines too); one access line per request, with its id.
    lines = [json.loads(ln) for ln in first.log.read_text().splitlines() if ln.startswith("{")]
    access = [ln for ln in lines if ln["logger"] == "stealthnav.access"]
    assert any(re.fullmatch(r"GET /api/health 200 [\d.]+ ms", ln["message"]) for ln in access)
    answers = [
        ln for ln in access if re.fullmatch(r"POST /api/sessions/\w+/answers 201 .*", ln["message"])
    ]
    assert len(answers) == 3 and all(
        ln["route"] == "/api/sessions/{session_id}/answers" for ln in answers
    )
    assert len({ln["request_id"] for ln in access}) == len(access)

    second = Served(data, tmp_path / "second.log")
    try:
        assert _token_printed(second.log) is None  # kept from the first start, not made again
        with httpx.Client(base_url=second.url, timeout=60) as c:
            assert len(c.get("/api/scenes").json()) == 1  # the demo world is not loaded twice
            assert c.get(f"/api/sessions/{s['id']}/weights").json() == weights
            assert c.get(f"/api/sessions/{s['id']}/query").json() == pending
            again = c.get(
                f"/api/sessions/{s['id']}/export", headers={"Authorization": f"Bearer {admin}"}
            )
            assert again.status_code == 200
            assert again.json()["answers"] == export["answers"]
            r = c.post(f"/api/sessions/{s['id']}/answers", json={"query_id": pending["query_id"], "choice": "a"},
                       headers={"X-Session-Token": s["token"]})  # fmt: skip
            assert r.status_code == 201 and r.json()["n_answers"] == 4
    finally:
        second.stop()
