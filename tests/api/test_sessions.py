"""Labelling sessions: creation and its refusals, the stable query, idempotent answers, undo,
weights, rebuilding the belief from stored answers, admin endpoints, concurrent answers."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import pytest
from fastapi.testclient import TestClient

Session = dict[str, Any]


def _query(client: TestClient, s: Session) -> dict[str, Any]:
    r = client.get(f"/api/sessions/{s['id']}/query")
    assert r.status_code == 200, r.text
    return dict(r.json())


def _answer(
    client: TestClient, s: Session, query_id: str, choice: str, token: str | None = None
) -> Any:
    return client.post(
        f"/api/sessions/{s['id']}/answers",
        json={"query_id": query_id, "choice": choice},
        headers={"X-Session-Token": token or s["token"]},
    )


def _label(client: TestClient, s: Session, choices: list[str]) -> list[dict[str, Any]]:
    out = []
    for choice in choices:
        q = _query(client, s)
        r = _answer(client, s, q["query_id"], choice)
        assert r.status_code == 201, r.text
        out.append(r.json())
    return out


# ---------------------------------------------------------------------- creating
def test_create_returns_the_session_and_its_token(
    client: TestClient, make_session: Callable[..., Session], scene_id: str
) -> None:
    s = make_session()
    assert {"id", "token", "scene_id", "mode", "features", "n_candidates"} <= set(s)
    assert s["scene_id"] == scene_id and s["mode"] == "traversability"
    scene = client.get(f"/api/scenes/{scene_id}").json()
    assert s["features"] == list(scene["groups"])
    assert 2 <= s["n_candidates"] <= 6 and s["requested"] == 6
    assert s["n_answers"] == 0 and s["status"] == "open"
    got = client.get(f"/api/sessions/{s['id']}").json()
    assert "token" not in got
    assert got["n_answers"] == 0 and got["n_candidates"] == s["n_candidates"]


def test_a_concealment_session_needs_an_adversary(
    client: TestClient, make_session: Callable[..., Session], scene_id: str, mission: dict[str, Any]
) -> None:
    body = {"scene_id": scene_id, "annotator": "a", "mode": "concealment", "start": mission["start"],
            "goal": mission["goal"], "n_candidates": 4}  # fmt: skip
    r = client.post("/api/sessions", json=body)
    assert r.status_code == 400
    assert "adversary" in r.json()["detail"]
    s = make_session(mode="concealment", adversary=mission["adversary"], n_candidates=4)
    assert s["mode"] == "concealment" and s["adversary"] == mission["adversary"]


@pytest.mark.parametrize(
    ("change", "word"),
    [
        ({"start": [-5.0, 10.0]}, "start"),
        ({"goal": [10.0, 900.0]}, "goal"),
        ({"adversary": [1e6, 1.0]}, "adversary"),
    ],
)
def test_points_off_the_map_are_a_400_naming_which(
    client: TestClient, scene_id: str, mission: dict[str, Any], change: dict[str, Any], word: str
) -> None:
    body = {"scene_id": scene_id, "annotator": "a", "mode": "traversability", **mission, **change}
    r = client.post("/api/sessions", json=body)
    assert r.status_code == 400
    detail = r.json()["detail"]
    assert f"The {word} " in detail and "off the map" in detail


@pytest.mark.parametrize("which", ["start", "goal"])
def test_a_start_or_goal_inside_an_obstacle_is_a_400_naming_which(
    client: TestClient,
    scene_id: str,
    mission: dict[str, Any],
    obstacle_point: list[float],
    which: str,
) -> None:
    body = {"scene_id": scene_id, "annotator": "a", "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"], which: obstacle_point}  # fmt: skip
    r = client.post("/api/sessions", json=body)
    assert r.status_code == 400
    assert f"The {which} " in r.json()["detail"] and "obstacle" in r.json()["detail"]


@pytest.mark.parametrize(
    "change",
    [
        {"mode": "speed"},
        {"start": [1.0]},
        {"start": [1.0, "x"]},
        {"n_candidates": 1},
        {"n_candidates": 10_000},
        {"acquisition": "psychic"},
        {"annotator": ""},
    ],
)
def test_bodies_outside_the_schema_are_a_422(
    client: TestClient, scene_id: str, mission: dict[str, Any], change: dict[str, Any]
) -> None:
    body = {"scene_id": scene_id, "annotator": "a", "mode": "traversability", **mission, **change}
    assert client.post("/api/sessions", json=body).status_code == 422


def test_an_unknown_scene_is_a_404(client: TestClient, mission: dict[str, Any]) -> None:
    body = {"scene_id": "nope", "annotator": "a", "mode": "traversability", **mission}
    r = client.post("/api/sessions", json=body)
    assert r.status_code == 404 and "nope" in r.json()["detail"]


def test_unknown_session_is_a_404_everywhere(client: TestClient, admin: dict[str, str]) -> None:
    for method, path, kw in [
        ("get", "/api/sessions/nope", {}),
        ("get", "/api/sessions/nope/query", {}),
        ("post", "/api/sessions/nope/answers", {"json": {"query_id": "q", "choice": "a"}}),
        ("delete", "/api/sessions/nope/answers/last", {}),
        ("get", "/api/sessions/nope/weights", {}),
        ("get", "/api/sessions/nope/export", {"headers": admin}),
        ("delete", "/api/sessions/nope", {"headers": admin}),
        ("get", "/api/queries/nope", {}),
    ]:
        r = getattr(client, method)(path, **kw)
        assert r.status_code == 404, (method, path, r.text)
        assert "nope" in r.json()["detail"]


# ---------------------------------------------------------------------- querying
def test_the_query_is_stable_until_answered(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    s = make_session()
    q1, q2 = _query(client, s), _query(client, s)
    assert q1 == q2
    assert q1["index"] == 0
    assert q1["a"]["trajectory_id"] != q1["b"]["trajectory_id"]
    for side in ("a", "b"):
        pts = q1[side]["points"]
        assert len(pts) >= 2 and all(len(p) == 2 for p in pts)
    detail = client.get(f"/api/queries/{q1['query_id']}").json()
    assert detail["answer"] is None and detail["a"] == q1["a"]
    _answer(client, s, q1["query_id"], "a")
    q3 = _query(client, s)
    assert q3["query_id"] != q1["query_id"] and q3["index"] == 1
    assert {q3["a"]["trajectory_id"], q3["b"]["trajectory_id"]} != {
        q1["a"]["trajectory_id"],
        q1["b"]["trajectory_id"],
    }
    assert client.get(f"/api/queries/{q1['query_id']}").json()["answer"]["choice"] == "a"


def test_a_pair_is_never_asked_twice_and_the_session_completes(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    s = make_session(n_candidates=3)
    k = s["n_candidates"]
    pairs = set()
    for _ in range(k * (k - 1) // 2):
        q = _query(client, s)
        pair = frozenset((q["a"]["trajectory_id"], q["b"]["trajectory_id"]))
        assert pair not in pairs
        pairs.add(pair)
        assert _answer(client, s, q["query_id"], "skip").status_code == 201
    r = client.get(f"/api/sessions/{s['id']}/query")
    assert r.status_code == 409 and "complete" in r.json()["detail"]
    assert client.get(f"/api/sessions/{s['id']}").json()["status"] == "complete"


# ---------------------------------------------------------------------- answering
def test_answers_are_idempotent_per_query(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    s = make_session()
    q = _query(client, s)
    first = _answer(client, s, q["query_id"], "b")
    assert first.status_code == 201
    body = first.json()
    assert body["n_answers"] == 1 and body["query_id"] == q["query_id"]
    assert set(body["weights"]) >= {
        "mode",
        "features",
        "mean",
        "std",
        "n_answers",
        "convergence",
        "centred",
    }
    again = _answer(client, s, q["query_id"], "b")
    assert again.status_code == 200
    assert again.json() == body
    other = _answer(client, s, q["query_id"], "a")
    assert other.status_code == 409 and "already answered" in other.json()["detail"]
    assert client.get(f"/api/sessions/{s['id']}").json()["n_answers"] == 1


def test_a_query_that_is_not_the_current_one_is_a_409(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    s = make_session()
    q0 = _query(client, s)
    _answer(client, s, q0["query_id"], "a")
    _answer(client, s, _query(client, s)["query_id"], "a")
    for stale in ("not-a-query", make_session()["id"]):
        r = _answer(client, s, stale, "a")
        assert r.status_code == 409 and "not the current query" in r.json()["detail"]
    other = make_session()
    r = _answer(client, s, _query(client, other)["query_id"], "a")
    assert r.status_code == 409


def test_changing_a_session_needs_its_token(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    s, other = make_session(), make_session()
    q = _query(client, s)
    url = f"/api/sessions/{s['id']}/answers"
    r = client.post(url, json={"query_id": q["query_id"], "choice": "a"})
    assert r.status_code == 401 and "X-Session-Token" in r.json()["detail"]
    assert _answer(client, s, q["query_id"], "a", token=other["token"]).status_code == 401
    assert client.delete(f"/api/sessions/{s['id']}/answers/last").status_code == 401
    assert client.get(f"/api/sessions/{s['id']}").json()["n_answers"] == 0


@pytest.mark.parametrize(
    "body", [{"query_id": "x"}, {"query_id": "x", "choice": "c"}, {"choice": "a"}]
)
def test_answers_outside_the_schema_are_a_422(
    client: TestClient, make_session: Callable[..., Session], body: dict[str, Any]
) -> None:
    s = make_session()
    r = client.post(
        f"/api/sessions/{s['id']}/answers", json=body, headers={"X-Session-Token": s["token"]}
    )
    assert r.status_code == 422


def test_undo_makes_the_last_query_current_again(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    s = make_session()
    h = {"X-Session-Token": s["token"]}
    first, second = _label(client, s, ["a", "b"])
    q2 = client.get(f"/api/sessions/{s['id']}/query").json()
    r = client.delete(f"/api/sessions/{s['id']}/answers/last", headers=h)
    assert r.status_code == 200
    body = r.json()
    assert body["undone_answer_id"] == second["answer_id"]
    assert body["n_answers"] == 1
    assert body["weights"] == first["weights"]
    q = _query(client, s)
    assert q["query_id"] == second["query_id"]
    assert _answer(client, s, q2["query_id"], "a").status_code == 409  # the discarded next query
    redo = _answer(client, s, q["query_id"], "a")  # another choice is fine after undo
    assert redo.status_code == 201 and redo.json()["n_answers"] == 2
    client.delete(f"/api/sessions/{s['id']}/answers/last", headers=h)
    client.delete(f"/api/sessions/{s['id']}/answers/last", headers=h)
    r = client.delete(f"/api/sessions/{s['id']}/answers/last", headers=h)
    assert r.status_code == 409 and "no answer" in r.json()["detail"]
    assert _query(client, s)["query_id"] == first["query_id"]


# ---------------------------------------------------------------------- weights
def test_weights_have_the_contract_shape(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    for features in ("thesis", "metres"):
        s = make_session(features=features)
        _label(client, s, ["a", "skip", "equal"])
        w = client.get(f"/api/sessions/{s['id']}/weights").json()
        assert w["mode"] == "traversability" and w["features"] == s["feature_names"]
        assert w["features"][: len(s["features"])] == s["features"]  # the groups come first
        assert set(w["mean"]) == set(w["std"]) == set(w["costmap_weights"]) == set(w["features"])
        norm = sum(v * v for v in w["mean"].values()) ** 0.5
        assert norm == pytest.approx(1.0, abs=1e-6)
        assert w["n_answers"] == 3  # the skip counts
        assert 0.0 <= w["convergence"] <= 1.0
        assert isinstance(w["centred"], bool)
        assert w["feature_kind"] == features == w["learner"]["features"]
    # The thesis's features are the groups, as they always were.
    assert s["feature_names"] != s["features"]
    thesis = make_session(features="thesis")
    assert thesis["feature_names"] == thesis["features"]


def test_the_belief_rebuilt_from_stored_answers_gives_the_same_weights(
    client: TestClient,
    make_session: Callable[..., Session],
    as_answer_weights: Callable[[dict[str, Any]], dict[str, Any]],
) -> None:
    s = make_session(seed=11)
    answers = _label(client, s, ["a", "b", "a", "equal"])
    held = client.get(f"/api/sessions/{s['id']}/weights").json()
    assert as_answer_weights(held) == answers[-1]["weights"]
    client.app.state.runtime.clear_caches()  # type: ignore[attr-defined]  # as after a restart
    rebuilt = client.get(f"/api/sessions/{s['id']}/weights").json()
    assert rebuilt == held
    nxt = _query(client, s)
    client.app.state.runtime.clear_caches()  # type: ignore[attr-defined]
    assert _answer(client, s, nxt["query_id"], "b").status_code == 201


# ---------------------------------------------------------------------- admin
def test_listing_sessions_is_for_admins_newest_first(
    client: TestClient, make_session: Callable[..., Session], admin: dict[str, str]
) -> None:
    older, newer = make_session(), make_session()
    assert client.get("/api/sessions").status_code == 401
    r = client.get("/api/sessions", headers=admin)
    assert r.status_code == 200
    ids = [x["id"] for x in r.json()]
    assert ids.index(newer["id"]) < ids.index(older["id"])
    assert all("token" not in x for x in r.json())


def test_export_has_the_whole_record(
    client: TestClient, make_session: Callable[..., Session], admin: dict[str, str]
) -> None:
    s = make_session()
    given = _label(client, s, ["a", "b"])
    assert client.get(f"/api/sessions/{s['id']}/export").status_code == 401
    r = client.get(f"/api/sessions/{s['id']}/export", headers=admin)
    assert r.status_code == 200
    rec = r.json()
    assert rec["session"]["id"] == s["id"] and rec["session"]["n_answers"] == 2
    assert len(rec["candidates"]) == s["n_candidates"]
    assert list(rec["candidates"][0]["features"]) == s["feature_names"]
    assert [q["index"] for q in rec["queries"]] == [0, 1, 2]
    assert [a["answer_id"] for a in rec["answers"]] == [g["answer_id"] for g in given]
    assert [a["weights"] for a in rec["answers"]] == [g["weights"] for g in given]
    for a in rec["answers"]:
        assert a["answered_at"] and a["shown_at"] and a["response_ms"] >= 0
        assert a["annotator"] == "tester"
    assert rec["weights"] == given[-1]["weights"]
    sides = {q["swapped"] for q in rec["queries"]}
    assert sides <= {True, False}


def test_delete_a_session_is_for_admins(
    client: TestClient, make_session: Callable[..., Session], admin: dict[str, str]
) -> None:
    s = make_session()
    q = _query(client, s)
    _answer(client, s, q["query_id"], "a")
    assert client.delete(f"/api/sessions/{s['id']}").status_code == 401
    assert client.delete(f"/api/sessions/{s['id']}", headers=admin).status_code == 204
    assert client.get(f"/api/sessions/{s['id']}").status_code == 404
    assert client.get(f"/api/queries/{q['query_id']}").status_code == 404


# ---------------------------------------------------------------------- concurrency
def test_concurrent_double_clicks_store_one_answer(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    s = make_session()
    q = _query(client, s)
    statuses: list[int] = []
    bodies: list[dict[str, Any]] = []
    lock = threading.Lock()

    def click() -> None:
        r = _answer(client, s, q["query_id"], "a")
        with lock:
            statuses.append(r.status_code)
            bodies.append(r.json())

    threads = [threading.Thread(target=click) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(statuses) == [200] * 5 + [201]
    assert len({b["answer_id"] for b in bodies}) == 1
    assert client.get(f"/api/sessions/{s['id']}").json()["n_answers"] == 1


def test_the_database_refuses_a_second_answer_to_one_query(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    """The unique (session, query) guard holds even for a writer that skips the service's checks."""
    from sqlalchemy.exc import IntegrityError

    from backend.store.models import AnswerRow

    s = make_session()
    q = _query(client, s)
    _answer(client, s, q["query_id"], "a")
    runtime = client.app.state.runtime  # type: ignore[attr-defined]
    with runtime.session_factory() as db:
        db.add(AnswerRow(session_id=s["id"], query_id=q["query_id"], choice="b", annotator="x"))
        with pytest.raises(IntegrityError):
            db.commit()


# ---------------------------------------------------------------------- several processes
def test_two_servers_on_one_database_share_a_session(
    client: TestClient,
    make_session: Callable[..., Session],
    as_answer_weights: Callable[[dict[str, Any]], dict[str, Any]],
) -> None:
    """A second app (its own caches and beliefs, as another worker process) takes over mid-session."""
    from backend.app import create_app

    s = make_session(seed=8)
    with TestClient(create_app(client.app.state.runtime.settings)) as other:  # type: ignore[attr-defined]
        q = _query(client, s)
        assert _query(other, s) == q
        first = _answer(client, s, q["query_id"], "a").json()
        assert _answer(other, s, q["query_id"], "a").json() == first  # idempotent across servers
        assert _answer(other, s, q["query_id"], "b").status_code == 409
        w = other.get(f"/api/sessions/{s['id']}/weights").json()
        assert as_answer_weights(w) == first["weights"]
        q2 = _query(other, s)
        second = _answer(other, s, q2["query_id"], "b")
        assert second.status_code == 201
        w = client.get(f"/api/sessions/{s['id']}/weights").json()
        assert as_answer_weights(w) == second.json()["weights"]
        assert _query(client, s) == _query(other, s)
