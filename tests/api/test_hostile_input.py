"""Hostile input: whatever odd bytes a client sends, the answer is a clear 4xx, never a 500.

Each case here is one a fuzzer or a careless client found: numbers JSON cannot carry,
integers the database cannot hold, characters a column cannot store, a map resolution
so small that the sight lines divided by zero. Every refusal is ``{"detail": "<sentence>"}``
(or FastAPI's 422 list naming the field) and leaves what was stored as it was.
"""

from __future__ import annotations

import io
from datetime import datetime, timedelta
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import event

from backend.services import sessions as sessions_service
from backend.world import World
from backend.world.formats import npz_bytes


def post_raw(client: TestClient, url: str, text: str) -> Any:
    """POST ``text`` verbatim as a JSON body (the stdlib encoder would refuse to write NaN)."""
    return client.post(url, content=text, headers={"Content-Type": "application/json"})


def field_errors(response: Any) -> dict[tuple[Any, ...], str]:
    """The 422 list as {location: message}."""
    assert response.status_code == 422, response.text
    return {tuple(e["loc"]): e["msg"] for e in response.json()["detail"]}


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_a_non_finite_coordinate_is_a_422_naming_the_field(
    client: TestClient, scene_id: str, literal: str
) -> None:
    r = post_raw(
        client, f"/api/scenes/{scene_id}/visibility", f'{{"adversary": [{literal}, 10.0]}}'
    )
    errors = field_errors(r)
    assert errors == {("body", "adversary", 0): "Input should be a finite number"}
    # The value is echoed back as text, since JSON has no spelling for it.
    assert r.json()["detail"][0]["input"] in ("NaN", "Infinity", "-Infinity")


def test_a_non_finite_session_point_is_a_422_and_stores_nothing(
    client: TestClient, scene_id: str, admin: dict[str, str], mission: dict[str, list[float]]
) -> None:
    before = len(client.get("/api/sessions", headers=admin).json())
    body = (
        f'{{"scene_id": "{scene_id}", "annotator": "fuzz", "mode": "concealment", '
        f'"start": {mission["start"]}, "goal": {mission["goal"]}, "adversary": [1.0, NaN]}}'
    )
    assert set(field_errors(post_raw(client, "/api/sessions", body))) == {("body", "adversary", 1)}
    assert len(client.get("/api/sessions", headers=admin).json()) == before


def test_a_non_finite_inflation_is_a_422(client: TestClient, scene_id: str) -> None:
    body = f'{{"scene_id": "{scene_id}", "inflation": {{"inflation_radius": Infinity}}}}'
    assert set(field_errors(post_raw(client, "/api/costmaps", body))) == {
        ("body", "inflation", "inflation_radius")
    }


@pytest.mark.parametrize("seed", [-1, 2**31, 2**63, 10**30])
def test_a_seed_the_database_cannot_hold_is_a_422_and_stores_nothing(
    client: TestClient,
    scene_id: str,
    admin: dict[str, str],
    mission: dict[str, list[float]],
    seed: int,
) -> None:
    before = len(client.get("/api/sessions", headers=admin).json())
    r = client.post(
        "/api/sessions",
        json={"scene_id": scene_id, "annotator": "fuzz", "mode": "traversability",
              "start": mission["start"], "goal": mission["goal"], "n_candidates": 3,
              "seed": seed},
    )  # fmt: skip
    assert set(field_errors(r)) == {("body", "seed")}
    assert len(client.get("/api/sessions", headers=admin).json()) == before


def test_the_largest_seed_is_kept(
    make_session: Any, client: TestClient, admin: dict[str, str]
) -> None:
    s = make_session(seed=2**31 - 1, n_candidates=3)
    assert s["seed"] == 2**31 - 1
    assert client.get(f"/api/sessions/{s['id']}").json()["seed"] == 2**31 - 1


@pytest.mark.parametrize("field", ["annotator", "scene_id"])
def test_a_nul_character_is_refused_on_every_database(
    client: TestClient,
    scene_id: str,
    admin: dict[str, str],
    mission: dict[str, list[float]],
    field: str,
) -> None:
    before = len(client.get("/api/sessions", headers=admin).json())
    body = {"scene_id": scene_id, "annotator": "fuzz", "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"], "n_candidates": 3}  # fmt: skip
    body[field] = body[field] + "\x00"
    r = client.post("/api/sessions", json=body)
    assert r.status_code in (400, 404, 422), r.text
    assert isinstance(r.json()["detail"], str if r.status_code != 422 else list)
    assert len(client.get("/api/sessions", headers=admin).json()) == before


def test_a_nul_character_in_an_id_is_a_refusal(
    client: TestClient, scene_id: str, admin: dict[str, str]
) -> None:
    # SQLite looks the id up and finds nothing (404); PostgreSQL cannot even compare it (400).
    for url in ("/api/scenes/a%00b", "/api/sessions/a%00b", "/api/costmaps/a%00b",
                "/api/ioc/a%00b", "/api/queries/a%00b"):  # fmt: skip
        r = client.get(url, headers=admin)
        assert r.status_code in (400, 404), (url, r.text)
        assert r.json()["detail"].endswith(".")
    r = client.post("/api/costmaps", json={"scene_id": scene_id,
                                           "traversability": {"session_id": "a\x00"}})  # fmt: skip
    assert r.status_code in (400, 404), r.text
    # The refused request left the database usable.
    assert client.get(f"/api/scenes/{scene_id}").status_code == 200


def test_a_nul_character_in_a_scene_name_is_a_422(
    client: TestClient, admin: dict[str, str]
) -> None:
    before = len(client.get("/api/scenes").json())
    r = client.post(
        "/api/scenes", json={"name": "a\x00b", "demo": {"seed": 1, "size": 64}}, headers=admin
    )
    assert set(field_errors(r)) == {("body", "name")}
    assert len(client.get("/api/scenes").json()) == before


@pytest.mark.parametrize("resolution", [5e-324, 1e-300, 0.0009])
def test_a_demo_finer_than_a_millimetre_is_a_422(
    client: TestClient, admin: dict[str, str], resolution: float
) -> None:
    before = len(client.get("/api/scenes").json())
    demo = {"seed": 1, "size": 64, "resolution": resolution}
    r = client.post("/api/scenes", json={"demo": demo}, headers=admin)
    assert set(field_errors(r)) == {("body", "demo", "resolution")}
    assert len(client.get("/api/scenes").json()) == before


def test_an_uploaded_map_finer_than_a_millimetre_is_a_400_and_leaves_nothing(
    client: TestClient, world: World
) -> None:
    # A denormal resolution once made the sight lines' step 0 m: a ZeroDivisionError (500).
    arrays = dict(np.load(io.BytesIO(npz_bytes(world)), allow_pickle=False))
    arrays["resolution"] = np.float64(5e-324)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    before = len(client.get("/api/scenes").json())
    r = client.post("/api/scenes/upload", files={"file": ("tiny.npz", buf.getvalue())})
    assert r.status_code == 400, r.text
    assert "metres per cell, at least 0.001" in r.json()["detail"]
    assert len(client.get("/api/scenes").json()) == before


def test_the_finest_demo_still_answers_visibility(
    client: TestClient, admin: dict[str, str]
) -> None:
    demo = {"seed": 1, "size": 64, "resolution": 0.001}
    r = client.post("/api/scenes", json={"demo": demo}, headers=admin)
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    v = client.post(
        f"/api/scenes/{sid}/visibility", json={"adversary": [0.0005, 0.0005], "eye_height": 0}
    )
    assert v.status_code == 200, v.text
    assert 0.0 < v.json()["visible_fraction"] <= 1.0


def test_an_upload_named_with_a_nul_is_a_422_and_leaves_nothing(
    client: TestClient, world: World
) -> None:
    before = len(client.get("/api/scenes").json())
    r = client.post(
        "/api/scenes/upload", data={"name": "yard\x00"}, files={"file": ("y.npz", npz_bytes(world))}
    )
    assert set(field_errors(r)) == {("body", "name")}
    assert len(client.get("/api/scenes").json()) == before


def test_a_scene_says_when_it_was_made_with_its_time_zone(
    client: TestClient, scene_id: str
) -> None:
    # An RFC 3339 date-time, as the schema promises: a naive one is not (SQLite drops the zone).
    for summary in (
        client.get(f"/api/scenes/{scene_id}").json(),
        client.get("/api/scenes").json()[0],
    ):
        made = datetime.fromisoformat(summary["created_at"].replace("Z", "+00:00"))
        assert made.utcoffset() == timedelta(0), summary["created_at"]


@pytest.mark.parametrize(
    "body",
    [b'{"adversary": [3, 3], "note": "\xff\xfe"}', b'{"adversary": [' + b"9" * 5000 + b", 3]}"],
)
def test_a_body_that_cannot_be_read_says_what_to_send(
    client: TestClient, scene_id: str, body: bytes
) -> None:
    r = client.post(
        f"/api/scenes/{scene_id}/visibility",
        content=body,
        headers={"Content-Type": "application/json"},
    )
    assert r.status_code == 400, r.text
    assert r.json() == {
        "detail": "The body could not be read as JSON: send UTF-8 text, "
        "with numbers of at most 4300 digits."
    }


def test_other_http_refusals_keep_their_detail(client: TestClient) -> None:
    r = client.get("/api/no-such-endpoint")
    assert r.status_code == 404
    assert r.json() == {"detail": "Not Found"}
    assert client.put("/api/health").status_code == 405


def test_a_query_asked_while_its_session_is_deleted_is_a_404(
    client: TestClient, make_session: Any
) -> None:
    # The race a fuzzer found: DELETE lands between showing the pair and re-reading it.
    s = make_session(n_candidates=3, seed=5)
    factory = client.app.state.runtime.session_factory  # type: ignore[attr-defined]
    deleted: list[bool] = []

    def delete_once(_db: Any) -> None:
        if not deleted:
            deleted.append(True)
            with factory() as other:
                sessions_service.delete_session(other, s["id"])

    event.listen(factory, "after_commit", delete_once)
    try:
        r = client.get(f"/api/sessions/{s['id']}/query")
    finally:
        event.remove(factory, "after_commit", delete_once)
    assert deleted
    assert r.status_code == 404, r.text
    assert r.json() == {"detail": f"There is no labelling session '{s['id']}'."}


def test_weights_leaving_a_group_out_are_a_400_naming_it_as_documented(
    client: TestClient, scene_id: str, world: World
) -> None:
    weights = {g: 1.0 for g in world.group_names[1:]}
    r = client.post(
        "/api/costmaps", json={"scene_id": scene_id, "traversability": {"weights": weights}}
    )
    assert r.status_code == 400, r.text
    assert world.group_names[0] in r.json()["detail"]
    doc = client.get("/openapi.json").json()["components"]["schemas"]["LayerSource"]
    assert "none left out" in doc["properties"]["weights"]["description"]
