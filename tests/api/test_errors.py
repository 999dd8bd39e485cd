"""The error contract: refusals are one-sentence details; our own failures are a bare 500."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from fastapi import APIRouter
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.config import Settings


def test_an_unexpected_error_is_a_500_that_leaks_nothing_and_is_logged(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    app = create_app(
        Settings(data_dir=tmp_path, prepare_on_start=False, belief_workers=0, log_requests=False)
    )
    broken = APIRouter()

    @broken.get("/api/broken")
    def fail() -> None:
        raise RuntimeError("secret internal state /etc/passwd")

    @broken.get("/api/refused")
    def refuse() -> None:
        raise ValueError("The goal [3, 4] is unreachable from the start.")

    app.include_router(broken)
    with TestClient(app, raise_server_exceptions=False) as c, caplog.at_level(logging.ERROR):
        r = c.get("/api/broken")
        assert r.status_code == 500
        rid = r.headers["x-request-id"]  # to find the traceback by
        assert r.json() == {
            "detail": f"The server failed on this request; the error has been logged with "
            f"request id {rid}."
        }
        assert "secret" not in r.text
        assert "secret internal state" in caplog.text  # the traceback goes to the log
        r = c.get("/api/refused")
        assert r.status_code == 400
        assert r.json() == {"detail": "The goal [3, 4] is unreachable from the start."}


def test_the_request_log_has_one_line_per_request(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    app = create_app(Settings(data_dir=tmp_path, prepare_on_start=False, belief_workers=0))
    with TestClient(app) as c, caplog.at_level(logging.INFO, logger="stealthnav.access"):
        c.get("/api/health")
        c.get("/api/no-such-path")
    lines = [r.getMessage() for r in caplog.records if r.name == "stealthnav.access"]
    assert len(lines) == 2
    assert lines[0].startswith("GET /api/health 200 ") and lines[0].endswith(" ms")
    assert lines[1].startswith("GET /api/no-such-path 404 ")


def test_the_admin_token_is_made_once_and_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    settings = Settings(data_dir=tmp_path, admin_token=None, demo_size=64, belief_workers=0)
    with TestClient(create_app(settings)) as c:
        token = c.app.state.runtime.admin_token  # type: ignore[attr-defined]
        assert token in capsys.readouterr().out
        assert (
            c.get("/api/sessions", headers={"Authorization": f"Bearer {token}"}).status_code == 200
        )
    with TestClient(create_app(settings)) as c:
        assert c.app.state.runtime.admin_token == token  # type: ignore[attr-defined]
        assert token not in capsys.readouterr().out
    assert (tmp_path / "admin_token").stat().st_mode & 0o077 == 0
