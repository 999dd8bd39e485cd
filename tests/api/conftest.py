"""Fixtures of the API tests: one app per database backend, a demo scene, session factories.

Every test that takes ``client`` runs twice: on SQLite (a file in a temporary data
dir) and on PostgreSQL at 127.0.0.1:5432 (database ``test``), each run in a schema
of its own that is dropped afterwards. The PostgreSQL runs are skipped, saying so,
only when no server answers there.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from typing import Any

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient
from scipy.ndimage import distance_transform_edt

from backend.app import create_app
from backend.config import Settings
from backend.services.sessions.views import WeightsView
from backend.world import World

ADMIN_TOKEN = "test-admin-token"
ADMIN = {"Authorization": f"Bearer {ADMIN_TOKEN}"}
DEMO_SEED = 1
DEMO_SIZE = 64


@pytest.fixture(
    scope="session", params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]
)
def database_url(
    request: pytest.FixtureRequest, postgres_schema_factory: Callable[[], str]
) -> str | None:
    """None (the data dir's SQLite file) or a PostgreSQL URL with its own schema."""
    return None if request.param == "sqlite" else postgres_schema_factory()


def api_settings(data_dir: Any, database_url: str | None, **changes: Any) -> Settings:
    values: dict[str, Any] = {
        "data_dir": data_dir,
        "database_url": database_url,
        "admin_token": ADMIN_TOKEN,
        "demo_seed": DEMO_SEED,
        "demo_size": DEMO_SIZE,
        "max_upload_bytes": 2_000_000,
        "log_requests": False,
        "belief_workers": 0,
        # Fits in a thread of this process, as beliefs are: an app starts no fit processes
        # (two, seconds each). tests/api/test_study_fits.py and tests/services/test_fits.py
        # run the fit worker processes.
        "study_fit_workers": 0,
    }
    values.update(changes)
    return Settings(**values)


@pytest.fixture(scope="session")
def make_settings() -> Callable[..., Settings]:
    """``api_settings``: the API tests' settings for a data dir and database, with changes."""
    return api_settings


@pytest.fixture(scope="session")
def client(
    tmp_path_factory: pytest.TempPathFactory, database_url: str | None
) -> Iterator[TestClient]:
    """A client of one app, migrated, holding the 64 x 64 demo scene."""
    settings = api_settings(tmp_path_factory.mktemp("data"), database_url)
    with TestClient(create_app(settings)) as c:
        yield c


@pytest.fixture(scope="session")
def scene_id(client: TestClient) -> str:
    """The demo scene the app loaded at start."""
    return str(client.get("/api/scenes").json()[0]["id"])


@pytest.fixture(scope="session")
def world(demo_world_64: World) -> World:
    """The world of the demo scene (the same seed and size as the app's)."""
    return demo_world_64


def open_points(world: World, clearance_m: float = 4.0) -> np.ndarray:
    """(N, 2) [x, y] centres of cells at least ``clearance_m`` from any obstacle or water."""
    blocked = world.lethal_mask | (world.labels == world.classes.index("water"))
    far = distance_transform_edt(~blocked) * world.resolution >= clearance_m
    rows, cols = np.nonzero(far)
    return world.grid.cells_to_points(np.stack([rows, cols], axis=1))


@pytest.fixture(scope="session")
def open_ground() -> Callable[[World], np.ndarray]:
    """The ``open_points`` of a world: cell centres well away from obstacles and water."""
    return open_points


@pytest.fixture(scope="session")
def mission(world: World) -> dict[str, list[float]]:
    """A start and a goal in open ground, far apart, and an adversary between them."""
    pts = open_points(world)
    start = pts[np.argmin(pts.sum(axis=1))]
    goal = pts[np.argmax(pts.sum(axis=1))]
    middle = pts[np.argmin(np.linalg.norm(pts - (start + goal) / 2, axis=1))]
    return {"start": start.tolist(), "goal": goal.tolist(), "adversary": middle.tolist()}


@pytest.fixture
def obstacle_point(world: World) -> list[float]:
    """The [x, y] of a cell of a lethal class."""
    r, c = np.argwhere(world.lethal_mask)[0]
    return list(world.grid.cell_to_world(int(r), int(c)))


@pytest.fixture
def make_session(
    client: TestClient, scene_id: str, mission: dict[str, list[float]]
) -> Callable[..., dict[str, Any]]:
    """Create a labelling session (6 candidates by default); returns the 201 body."""

    def make(**changes: Any) -> dict[str, Any]:
        body: dict[str, Any] = {
            "scene_id": scene_id,
            "annotator": "tester",
            "mode": "traversability",
            "start": mission["start"],
            "goal": mission["goal"],
            "n_candidates": 6,
            "seed": 3,
        }
        body.update(changes)
        r = client.post("/api/sessions", json=body)
        assert r.status_code == 201, r.text
        return dict(r.json())

    return make


def label_session(client: httpx.Client, s: dict[str, Any], choices: list[str]) -> list[Any]:
    """Answer session ``s``'s current query with each of ``choices`` in turn (each a 201).

    Returns the answer replies, oldest first.
    """
    replies = []
    for choice in choices:
        q = client.get(f"/api/sessions/{s['id']}/query").json()
        r = client.post(
            f"/api/sessions/{s['id']}/answers",
            json={"query_id": q["query_id"], "choice": choice},
            headers={"X-Session-Token": s["token"]},
        )
        assert r.status_code == 201, r.text
        replies.append(r.json())
    return replies


@pytest.fixture(scope="session")
def label() -> Callable[[httpx.Client, dict[str, Any], list[str]], list[Any]]:
    """``label_session``: answer a session's queries through a client, checking each is taken."""
    return label_session


def answer_weights(weights: dict[str, Any]) -> dict[str, Any]:
    """The part of ``GET /api/sessions/{id}/weights`` an answer's reply carries as its weights
    (the weights endpoint adds the annotator model and the learner)."""
    return {f.name: weights[f.name] for f in dataclasses.fields(WeightsView)}


@pytest.fixture(scope="session")
def as_answer_weights() -> Callable[[dict[str, Any]], dict[str, Any]]:
    """``answer_weights``: the weights endpoint's reply cut to what an answer's reply holds."""
    return answer_weights


@pytest.fixture(scope="session")
def admin() -> dict[str, str]:
    """The admin's Authorization header."""
    return dict(ADMIN)
