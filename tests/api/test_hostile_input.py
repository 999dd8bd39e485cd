"""Hostile input: whatever odd bytes a client sends, the answer is a clear 4xx, never a 500.

Each case here is one a fuzzer or a careless client found: numbers JSON cannot carry,
integers the database cannot hold, characters a column cannot store, a map resolution
so small that the sight lines divided by zero. Every refusal is ``{"detail": "<sentence>"}``
(or FastAPI's 422 list naming the field) and leaves what was stored as it was.
"""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient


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
