"""A real ``stealthnav serve`` in a subprocess, and Chromium's flags: what browser tests drive.

Used by the browser tests (``tests/e2e``) and the page benchmark (``benchmarks/bench_pages.py``):
each starts its own server on free ports with its own data dir, so runs never share state.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[2]

CHROMIUM = Path("/usr/bin/chromium")
"""Debian's Chromium; the tests never download a browser."""

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


# Start / goal / adversary placements to try, as fractions of the map from its lower-left corner.
_MISSIONS = [
    ((0.14, 0.16), (0.84, 0.8), (0.55, 0.42)),
    ((0.12, 0.5), (0.88, 0.5), (0.5, 0.3)),
    ((0.16, 0.18), (0.86, 0.24), (0.5, 0.6)),
    ((0.5, 0.1), (0.5, 0.9), (0.3, 0.5)),
    ((0.15, 0.85), (0.85, 0.15), (0.6, 0.6)),
    ((0.3, 0.2), (0.7, 0.75), (0.45, 0.5)),
]


def map_point(scene: dict[str, Any], fx: float, fy: float) -> list[float]:
    """The [x, y] metres at fractions (fx, fy) of a scene summary's extent (from the lower left)."""
    ox, oy = scene["origin"]
    res = scene["resolution"]
    return [round(ox + fx * scene["width"] * res, 2), round(oy + fy * scene["height"] * res, 2)]


def passable_mission(api: httpx.Client, scene: dict[str, Any]) -> dict[str, list[float]]:
    """A start, goal and adversary the server accepts on ``scene`` (a path joins start and goal).

    Asks ``POST /api/plan`` with neutral weights, so that tests and benchmarks keep working
    when the demo world's layout changes.
    """
    neutral = {g: 0.0 for g in scene["groups"]}
    for s, g, a in _MISSIONS:
        mission = {
            "start": map_point(scene, *s),
            "goal": map_point(scene, *g),
            "adversary": map_point(scene, *a),
        }
        body = {
            "scene_id": scene["id"],
            **mission,
            "traversability": {"weights": neutral},
            "concealment": {"weights": neutral},
            "context": {"traversability": 0.5, "concealment": 0.5},
        }
        if api.post("/api/plan", json=body).status_code == 200:
            return mission
    raise RuntimeError(
        f"None of {len(_MISSIONS)} trial missions can be planned on scene {scene['id']}."
    )


def post_answer(api: httpx.Client, session: dict[str, Any], query_id: str, choice: str) -> None:
    """Answer query ``query_id`` of ``session`` (a ``POST /api/sessions`` body) with ``choice``.

    Raises ``httpx.HTTPStatusError`` when the server refuses the answer.
    """
    api.post(
        f"/api/sessions/{session['id']}/answers",
        json={"query_id": query_id, "choice": choice},
        headers={"X-Session-Token": session["token"]},
    ).raise_for_status()


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def end_process(process: subprocess.Popen[bytes] | None, sig: int = signal.SIGTERM) -> None:
    """Send ``sig`` to a running ``process`` and wait for it; kill it after 15 s."""
    if process is not None and process.poll() is None:
        process.send_signal(sig)
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=5)


def admin_context(browser: Any, server: LiveServer, width: int = 1280, height: int = 900) -> Any:
    """A browser context on ``server`` whose pages hold its admin token, as an admin's tab does."""
    context = browser.new_context(viewport={"width": width, "height": height}, base_url=server.url)
    context.add_init_script(
        f"sessionStorage.setItem('stealthnav.adminToken', {json.dumps(server.admin_token)})"
    )
    return context


def page_errors(page: Any) -> list[str]:
    """The uncaught errors of ``page`` from now on (a list that fills as they come)."""
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    return errors


class LiveServer:
    """``stealthnav serve`` on free ports over ``data_dir``, with a known admin token.

    ``env`` goes over the environment (e.g. ``DATABASE_URL``, which is otherwise
    dropped so that the data dir's SQLite file is used). Use as a context manager;
    ``url`` is its base URL once started.
    """

    def __init__(
        self,
        data_dir: Path,
        *,
        admin_token: str | None = None,
        start_timeout: float = 180.0,
        env: Mapping[str, str] | None = None,
    ) -> None:
        self.data_dir = Path(data_dir)
        self.env = dict(env or {})
        self.admin_token = admin_token or secrets.token_urlsafe(16)
        self.start_timeout = start_timeout
        self.port = free_port()
        self.viewer_port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log_path = self.data_dir / "server.log"
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> LiveServer:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        env = {
            **os.environ,
            "STEALTHNAV_ADMIN_TOKEN": self.admin_token,
            "PYTHONUNBUFFERED": "1",
        }
        env.pop("DATABASE_URL", None)
        env.update(self.env)
        cmd = [
            sys.executable, "-m", "backend.cli", "serve",
            "--host", "127.0.0.1", "--port", str(self.port),
            "--data-dir", str(self.data_dir), "--viewer-port", str(self.viewer_port),
        ]  # fmt: skip
        self._log = self.log_path.open("wb")
        self.process = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=self._log, stderr=subprocess.STDOUT
        )
        deadline = time.monotonic() + self.start_timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(
                    f"stealthnav serve exited with {self.process.returncode}:\n{self.log_tail()}"
                )
            try:
                if httpx.get(f"{self.url}/api/health", timeout=2.0).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.25)
        self.stop()
        raise RuntimeError(
            f"stealthnav serve did not answer within {self.start_timeout:.0f} s:\n{self.log_tail()}"
        )

    def log_tail(self, n: int = 40) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return "(no log)"

    def stop(self) -> None:
        end_process(self.process)
        self.process = None
        if getattr(self, "_log", None) is not None:
            self._log.close()
            self._log = None

    def client(self) -> httpx.Client:
        """An HTTP client of the server's API with the admin token."""
        return httpx.Client(
            base_url=self.url,
            timeout=120.0,
            headers={"Authorization": f"Bearer {self.admin_token}"},
        )

    def __enter__(self) -> LiveServer:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
