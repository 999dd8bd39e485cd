"""The viewer's endpoints on a real server socket: a query's recording and viser's client."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn

from backend.app import create_app, live_pairs
from backend.config import Settings
from backend.services.errors import NotFoundError
from viewer.recording import read_recording
from viewer.scene import A_COLOR, B_COLOR

# One server for the whole module: keep its tests on one xdist worker (make test uses loadgroup).
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("viewer_endpoint")]


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Any:
    data = tmp_path_factory.mktemp("viewer-api")
    # Beliefs in the server's thread: the viewer reads a query's pair, however it was chosen,
    # and two belief processes would take seconds to start.
    settings = Settings(
        data_dir=data, admin_token="admin", demo_size=96, log_requests=False, belief_workers=0
    )
    return create_app(settings)


@pytest.fixture(scope="module")
def server(app: Any) -> Iterator[tuple[str, Path]]:
    """The app under uvicorn on a free loopback port, on a 96 x 96 demo world; (url, data dir)."""
    data = app.state.runtime.settings.data_dir
    srv = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning"))
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 120
    while not srv.started:
        assert thread.is_alive() and time.monotonic() < deadline, "the server did not start"
        time.sleep(0.05)
    port = srv.servers[0].sockets[0].getsockname()[1]
    yield f"http://127.0.0.1:{port}", data
    srv.should_exit = True
    thread.join(timeout=30)


@pytest.fixture(scope="module")
def client(server: tuple[str, Path]) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server[0], timeout=120) as c:
        yield c


@pytest.fixture(scope="module")
def query(client: httpx.Client, open_query: Callable[..., dict[str, Any]]) -> dict[str, Any]:
    scene = client.get("/api/scenes").raise_for_status().json()[0]
    w, h = scene["width"], scene["height"]
    body = {
        "scene_id": scene["id"],
        "annotator": "viewer-test",
        "mode": "concealment",
        "start": [0.12 * w, 0.15 * h],
        "goal": [0.85 * w, 0.82 * h],
        "adversary": [0.5 * w, 0.55 * h],
        "n_candidates": 4,
    }
    return open_query(client, scene, body)


def test_the_scene_of_a_query_is_its_recording_built_once(
    client: httpx.Client, server: tuple[str, Path], query: dict[str, Any]
) -> None:
    path = f"/api/queries/{query['query_id']}/scene.viser"
    first = client.get(path)
    assert first.status_code == 200
    assert first.headers["content-type"] == "application/octet-stream"
    duration, messages = read_recording(first.content)
    assert duration > 5.0  # the replay
    lines = {m.name: m for m in messages if m.type == "LineSegmentsMessage"}
    assert lines["/trajectories/a"].body["props"]["colors"].tolist() == list(A_COLOR)
    assert lines["/trajectories/b"].body["props"]["colors"].tolist() == list(B_COLOR)
    # Trajectory A is the query's A: its first and last points, in the scene frame.
    a = lines["/trajectories/a"].body["props"]["points"].reshape(-1, 2, 3)
    assert len(a) == len(query["a"]["points"]) - 1
    assert {m.name for m in messages if m.type == "IcosphereMessage"} == {
        "/markers/start",
        "/markers/goal",
        "/markers/adversary",
    }

    cached = list((server[1] / "viewer").rglob(f"{query['query_id']}.viser"))
    assert len(cached) == 1
    mtime = cached[0].stat().st_mtime_ns
    second = client.get(path)
    assert second.content == first.content
    assert cached[0].stat().st_mtime_ns == mtime  # served from disk, not rebuilt


def test_an_unknown_query_has_no_scene(client: httpx.Client, server: tuple[str, Path]) -> None:
    for query_id in ("no-such-query", ".hidden", "bad id!"):
        r = client.get(f"/api/queries/{query_id}/scene.viser")
        assert r.status_code == 404
        assert "no query" in r.json()["detail"]
    # A path that tries to climb out of the cache never reaches it.
    assert client.get("/api/queries/..%2F..%2Fetc/scene.viser").status_code == 404
    assert not list((server[1] / "viewer").rglob("*.part"))


def test_the_viewer_is_visers_own_client_from_the_same_origin(client: httpx.Client) -> None:
    r = client.get("/viewer", params={"playbackPath": "/api/queries/x/scene.viser"})
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/html")
    assert "<title>Viser</title>" in r.text
    assert client.get("/viewer/..%2F..%2F__init__.py").status_code == 404
    assert client.get("/viewer/no-such-file.js").status_code == 404


def test_the_openapi_document_describes_the_scene_endpoint(client: httpx.Client) -> None:
    paths = client.get("/openapi.json").raise_for_status().json()["paths"]
    assert "/api/queries/{query_id}/scene.viser" in paths
    assert "404" in paths["/api/queries/{query_id}/scene.viser"]["get"]["responses"]


def test_the_live_viewer_reads_a_sessions_pair_without_marking_it_shown(
    app: Any, client: httpx.Client, query: dict[str, Any]
) -> None:
    before = client.get(f"/api/queries/{query['query_id']}").raise_for_status().json()
    scene = live_pairs(app.state.runtime.session_factory)(query["session_id"])
    assert scene.a.tolist() == query["a"]["points"]
    assert scene.b.tolist() == query["b"]["points"]
    assert scene.adversary is not None
    after = client.get(f"/api/queries/{query['query_id']}").raise_for_status().json()
    assert after["shown_at"] == before["shown_at"]
    with pytest.raises(NotFoundError, match="no-such-session"):
        live_pairs(app.state.runtime.session_factory)("no-such-session")
