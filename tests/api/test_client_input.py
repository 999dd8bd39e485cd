"""Whatever points a client sends, the answer is a result or a refusal, never a server error."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from backend.world import World

# Points around and beyond the 64 m demo map, including its edges.
coordinate = st.one_of(
    st.floats(min_value=-20.0, max_value=84.0, allow_nan=False),
    st.sampled_from([0.0, 63.999, 64.0, -0.001, 1e9, -1e9]),
)
point = st.lists(coordinate, min_size=2, max_size=2)
FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(start=point, goal=point)
def test_plan_is_a_path_or_a_400(
    client: TestClient, scene_id: str, world: World, start: Any, goal: Any
) -> None:
    weights = {g: 1.0 if g == "road" else 0.0 for g in world.group_names}
    r = client.post("/api/plan", json={"scene_id": scene_id, "start": start, "goal": goal,
                                       "traversability": {"weights": weights}})  # fmt: skip
    assert r.status_code in (200, 400), r.text
    if r.status_code == 400:
        assert r.json()["detail"].endswith(".")


@FAST
@given(adversary=point, eye=st.floats(min_value=0.0, max_value=50.0))
def test_visibility_is_a_fraction_or_a_400(
    client: TestClient, scene_id: str, adversary: Any, eye: float
) -> None:
    r = client.post(
        f"/api/scenes/{scene_id}/visibility", json={"adversary": adversary, "eye_height": eye}
    )
    assert r.status_code in (200, 400), r.text
    if r.status_code == 200:
        assert 0.0 <= r.json()["visible_fraction"] <= 1.0


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(start=point, goal=point)
def test_session_creation_is_a_session_or_a_400(
    client: TestClient, scene_id: str, start: Any, goal: Any
) -> None:
    r = client.post("/api/sessions", json={"scene_id": scene_id, "annotator": "fuzz", "mode": "traversability",
                                           "start": start, "goal": goal, "n_candidates": 3})  # fmt: skip
    assert r.status_code in (201, 400), r.text
