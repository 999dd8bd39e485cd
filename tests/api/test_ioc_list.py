"""``GET /api/ioc``: every IOC fit, newest first, optionally of one scene (no token needed)."""

from __future__ import annotations

from collections.abc import Callable
from datetime import datetime
from typing import Any

import numpy as np
from fastapi.testclient import TestClient

from backend.world import World
from backend.world.formats import npz_bytes


def _strip_scene(client: TestClient, make_flat_world: Callable[..., World], name: str) -> Any:
    """A 10 x 16 scene, grass on top and sand below, and a demonstration that keeps to grass."""
    w = make_flat_world(
        10, 16, cells={"sand": [(r, c) for r in range(5, 10) for c in range(16)]}, name=name
    )
    r = client.post("/api/scenes/upload", files={"file": (f"{name}.npz", npz_bytes(w))})
    assert r.status_code == 201, r.text
    cells = [(7, 1), (6, 2), (5, 3), (4, 4), (3, 5)] + [(3, c) for c in range(6, 10)]
    cells += [(4, 10), (5, 11), (6, 12), (7, 13)]
    return r.json()["id"], w.grid.cells_to_points(np.array(cells)).tolist()


def _fit(client: TestClient, scene_id: str, demo: list[list[float]], **extra: Any) -> Any:
    body = {"scene_id": scene_id, "mode": "traversability", "demonstrations": [demo], **extra}
    r = client.post("/api/ioc", json=body)
    assert r.status_code == 201, r.text
    return r.json()


def test_the_fits_are_listed_newest_first_and_by_scene(
    client: TestClient, make_flat_world: Callable[..., World]
) -> None:
    one, demo = _strip_scene(client, make_flat_world, "strip-one")
    two, _ = _strip_scene(client, make_flat_world, "strip-two")
    first = _fit(client, one, demo)
    second = _fit(client, two, demo)
    third = _fit(client, one, demo[::-1])

    r = client.get("/api/ioc", params={"scene_id": one})
    assert r.status_code == 200, r.text
    listed = r.json()
    assert [f["id"] for f in listed] == [third["id"], first["id"]]
    assert listed[1] == first  # the same record as the fit's own response
    assert set(listed[0]) == {
        "id", "scene_id", "mode", "weights", "iterations", "log_likelihood", "created_at",
    }  # fmt: skip
    assert listed[1]["weights"]["grass"] > listed[1]["weights"]["sand"]
    assert [f["id"] for f in client.get("/api/ioc", params={"scene_id": two}).json()] == [
        second["id"]
    ]

    everything = [f["id"] for f in client.get("/api/ioc").json()]
    assert everything.index(third["id"]) < everything.index(second["id"])
    assert everything.index(second["id"]) < everything.index(first["id"])
    times = [datetime.fromisoformat(f["created_at"]) for f in client.get("/api/ioc").json()]
    assert times == sorted(times, reverse=True)


def test_a_scene_without_fits_lists_none_and_an_unknown_scene_is_a_404(
    client: TestClient, make_flat_world: Callable[..., World]
) -> None:
    bare, _ = _strip_scene(client, make_flat_world, "strip-bare")
    assert client.get("/api/ioc", params={"scene_id": bare}).json() == []
    r = client.get("/api/ioc", params={"scene_id": "nope"})
    assert r.status_code == 404 and "nope" in r.json()["detail"]


def test_deleting_a_scene_takes_its_fits_off_the_list(
    client: TestClient, make_flat_world: Callable[..., World], admin: dict[str, str]
) -> None:
    gone, demo = _strip_scene(client, make_flat_world, "strip-gone")
    fit = _fit(client, gone, demo)
    assert client.delete(f"/api/scenes/{gone}", headers=admin).status_code == 204
    assert fit["id"] not in [f["id"] for f in client.get("/api/ioc").json()]


def test_the_list_is_documented(client: TestClient) -> None:
    op = client.get("/openapi.json").json()["paths"]["/api/ioc"]["get"]
    assert op["summary"] and "newest first" in op["summary"]
    assert [p["name"] for p in op["parameters"]] == ["scene_id"]
