"""Scene files live in the database: another data dir serves them, an old data dir upgrades."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import delete

from backend.app import create_app
from backend.config import Settings
from backend.store import make_engine
from backend.store.models import StoredFile

TOKEN = "scale-storage-token"


def _settings(data_dir: Path, url: str, **changes: Any) -> Settings:
    values: dict[str, Any] = {
        "data_dir": data_dir,
        "database_url": url,
        "admin_token": TOKEN,
        "demo_seed": 1,
        "demo_size": 64,
        "log_requests": False,
        "belief_workers": 0,
    }
    return Settings(**{**values, **changes})


def _forget_stored_files(url: str) -> None:
    """Make the database look like one from before scene files were stored in it."""
    engine = make_engine(url)
    with engine.begin() as conn:
        conn.execute(delete(StoredFile))
    engine.dispose()


def test_an_old_data_dir_uploads_its_scene_files_at_start(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'shared.db'}"
    with TestClient(create_app(_settings(tmp_path / "old", url))) as c:
        scene = c.get("/api/scenes").json()[0]
        png = c.get(f"/api/scenes/{scene['id']}/map.png").content
    _forget_stored_files(url)
    # Another data dir cannot serve a scene whose file only the first one holds ...
    with TestClient(create_app(_settings(tmp_path / "other", url))) as c:
        r = c.get(f"/api/scenes/{scene['id']}/map.png")
        assert r.status_code == 404 and "upload the scene again" in r.json()["detail"]
    # ... until the first one starts again (an upgrade): its files go into the database.
    with TestClient(create_app(_settings(tmp_path / "old", url))):
        pass
    with TestClient(create_app(_settings(tmp_path / "third", url))) as c:
        assert c.get(f"/api/scenes/{scene['id']}/map.png").content == png
        assert (tmp_path / "third" / "scenes" / f"{scene['id']}.npz").is_file()


def test_db_upgrade_uploads_the_data_dir_scene_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from backend.cli import main

    data = tmp_path / "data"
    url = f"sqlite:///{data / 'stealthnav.db'}"
    with TestClient(create_app(_settings(data, url))) as c:
        scene_id = c.get("/api/scenes").json()[0]["id"]
    _forget_stored_files(url)
    monkeypatch.delenv("DATABASE_URL", raising=False)
    assert main(["db", "upgrade", "--data-dir", str(data)]) == 0
    assert "1 scene files of the data dir now stored in it" in capsys.readouterr().out
    (data / "scenes" / f"{scene_id}.npz").unlink()  # the data dir is now only a cache
    with TestClient(create_app(_settings(data, url))) as c:
        assert c.get(f"/api/scenes/{scene_id}/map.png").status_code == 200
