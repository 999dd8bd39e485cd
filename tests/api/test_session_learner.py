"""A session's learner: the options of POST /api/sessions, kept with the session, rebuilt after a restart.

The learner is chosen by ``features`` (the preset), with ``user_model``,
``acquisition`` and ``batch`` on top; every bad setting is a 400 or 422 sentence.
The session keeps it, so its belief (and the pairs it asks) is the same function
of the answers after a restart, and a costmap of the session is built from weights
of the session's own kind.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.learning import LearnerConfig, select_batch
from backend.planning import build_costmap
from backend.sight import visibility
from backend.world import World

Session = dict[str, Any]


def _post(client: TestClient, body: dict[str, Any], **changes: Any) -> Any:
    return client.post("/api/sessions", json={**body, **changes})


@pytest.fixture
def body(scene_id: str, mission: dict[str, Any]) -> dict[str, Any]:
    """A small traversability session's request."""
    return {"scene_id": scene_id, "annotator": "tester", "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"], "n_candidates": 6, "seed": 5}  # fmt: skip


def _pairs(client: TestClient, s: Session, admin: dict[str, str]) -> list[frozenset[int]]:
    export = client.get(f"/api/sessions/{s['id']}/export", headers=admin).json()
    return [frozenset((q["a_index"], q["b_index"])) for q in export["queries"]]


def _features(client: TestClient, s: Session, admin: dict[str, str]) -> np.ndarray:
    export = client.get(f"/api/sessions/{s['id']}/export", headers=admin).json()
    names = s["feature_names"]
    return np.array([[c["features"][n] for n in names] for c in export["candidates"]])


# ---------------------------------------------------------------------- defaults and options
def test_a_new_session_gets_the_measured_default_learner(
    client: TestClient, body: dict[str, Any], world: World
) -> None:
    r = _post(client, body)
    assert r.status_code == 201, r.text
    s = r.json()
    assert s["learner"] == LearnerConfig.default().to_dict()
    assert s["feature_kind"] == "metres" and s["acquisition"] == "easy_information"
    assert s["features"] == list(world.group_names)  # the list of groups, as it always was
    assert s["feature_names"] == [*world.group_names, "ungrouped"]
    assert client.get(f"/api/sessions/{s['id']}").json()["learner"] == s["learner"]


def test_the_options_set_the_learner_and_show_in_every_summary(
    client: TestClient, body: dict[str, Any], admin: dict[str, str], world: World
) -> None:
    options = {"features": "metres", "acquisition": "mutual_information", "batch": "medoids",
               "batch_size": 2, "user_model": {"lapse": 0.05, "infer_beta": False, "beta": 15}}  # fmt: skip
    s = _post(client, body, **options).json()
    want = LearnerConfig.default().to_dict()
    want.update(acquisition="mutual_information", batch="medoids", batch_size=2)
    want["user_model"].update(lapse=0.05, infer_beta=False, beta=15.0)
    assert s["learner"] == want
    assert s["acquisition"] == "mutual_information"
    listed = {x["id"]: x for x in client.get("/api/sessions", headers=admin).json()}
    assert listed[s["id"]]["learner"] == want
    # "thesis" is the thesis's learner, with the options on top.
    t = _post(client, body, features="thesis", user_model={"lapse": 0.1}).json()
    thesis = LearnerConfig.thesis().to_dict()
    thesis["user_model"]["lapse"] = 0.1
    assert t["learner"] == thesis and t["acquisition"] == "mutual_information"
    assert t["feature_kind"] == "thesis" and t["feature_names"] == t["features"]
    # A batch method alone asks three pairs at a time.
    b = _post(client, body, batch="greedy").json()
    assert b["learner"]["batch"] == "greedy" and b["learner"]["batch_size"] == 3


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"user_model": {"lapse": 1.5}}, "user_model.lapse must be in [0, 1)"),
        ({"user_model": {"beta": -2}}, "user_model.beta must be positive"),
        ({"user_model": {"beta": "steep"}}, "user_model.beta must be a number"),
        ({"user_model": {"infer_beta": "yes"}}, "user_model.infer_beta must be true or false"),
        ({"user_model": {"lapse": 0.1, "noise": 2}}, "Unknown user_model setting(s) noise"),
        ({"user_model": {"equal_margin": 0}}, "infer_margin needs a positive equal_margin"),
        ({"features": "thesis", "user_model": {"response_time": True}},
         "response_time needs metres features"),
        ({"batch_size": 4}, "needs a batch method"),
    ],
)  # fmt: skip
def test_a_bad_learner_setting_is_a_400_naming_it(
    client: TestClient, body: dict[str, Any], changes: dict[str, Any], words: str
) -> None:
    r = _post(client, body, **changes)
    assert r.status_code == 400, r.text
    assert words in r.json()["detail"]


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"features": "miles"}, "features"),
        ({"acquisition": "guessing"}, "acquisition"),
        ({"batch": "clusters"}, "batch"),
        ({"batch": "dpp", "batch_size": 0}, "batch_size"),
        ({"batch": "dpp", "batch_size": 1000}, "batch_size"),
        ({"user_model": [0.1]}, "user_model"),
    ],
)
def test_a_learner_setting_outside_the_schema_is_a_422_naming_it(
    client: TestClient, body: dict[str, Any], changes: dict[str, Any], field: str
) -> None:
    r = _post(client, body, **changes)
    assert r.status_code == 422, r.text
    assert any(field in err["loc"] for err in r.json()["detail"])


# ---------------------------------------------------------------------- the weights endpoint
def test_the_weights_show_the_annotator_model_the_belief_learned(
    client: TestClient,
    body: dict[str, Any],
    label: Callable[..., list[Any]],
    world: World,
) -> None:
    s = _post(client, body).json()
    label(client, s, ["a", "b", "a", "equal"])
    w = client.get(f"/api/sessions/{s['id']}/weights").json()
    assert w["feature_kind"] == "metres" and w["learner"] == s["learner"]
    assert w["beta"]["inferred"] is True and w["beta"]["mean"] > 0 and w["beta"]["std"] > 0
    assert w["lapse"] == pytest.approx(0.1)
    assert w["equal_margin"]["inferred"] is True and w["equal_margin"]["std"] > 0
    assert set(w["uninformed_groups"]) <= set(world.group_names)
    assert set(w["uninformed_groups"]) <= set(w["uninformed"])
    # Metres weights plan as costs per metre within the costmap's range, the cheapest at -1.
    costs = np.array(list(w["costmap_weights"].values()))
    assert costs.max() == pytest.approx(-1.0) and costs.min() >= -3.0

    t = _post(client, body, features="thesis").json()
    label(client, t, ["a", "b"])
    tw = client.get(f"/api/sessions/{t['id']}/weights").json()
    assert tw["beta"] == {"mean": pytest.approx(20.0), "std": 0.0, "inferred": False}
    assert tw["lapse"] == 0.0 and tw["equal_margin"]["inferred"] is False
    assert tw["costmap_weights"] == pytest.approx(tw["mean"])
    # Groups every candidate crosses alike are reported by name.
    same = [g for g in world.group_names if g in tw["uninformed"]]
    assert tw["uninformed_groups"] == same


# ---------------------------------------------------------------------- restarts and batches
def test_a_restart_rebuilds_the_same_weights_and_pairs_with_a_non_default_learner(
    client: TestClient,
    body: dict[str, Any],
    label: Callable[..., list[Any]],
    admin: dict[str, str],
    as_answer_weights: Callable[[dict[str, Any]], dict[str, Any]],
) -> None:
    options = {"user_model": {"lapse": 0.2, "beta": 10, "infer_margin": False},
               "acquisition": "mutual_information", "batch": "medoids", "batch_size": 2}  # fmt: skip
    s = _post(client, body, **options).json()
    replies = label(client, s, ["a", "b", "equal", "a"])
    held = client.get(f"/api/sessions/{s['id']}/weights").json()
    assert as_answer_weights(held) == replies[-1]["weights"]
    pairs = _pairs(client, s, admin)
    runtime = client.app.state.runtime  # type: ignore[attr-defined]
    runtime.clear_caches()  # as after a restart
    assert client.get(f"/api/sessions/{s['id']}/weights").json() == held
    # Undo the last answer and give it again: the same query, the same weights.
    h = {"X-Session-Token": s["token"]}
    assert client.delete(f"/api/sessions/{s['id']}/answers/last", headers=h).status_code == 200
    runtime.clear_caches()
    again = label(client, s, ["a"])
    assert again[-1]["weights"] == replies[-1]["weights"]
    assert _pairs(client, s, admin) == pairs

    # The pairs are the medoids batches of the learner, chosen at each batch's start.
    learner = LearnerConfig.from_dict(s["learner"])
    phi = _features(client, s, admin)
    choices = [("a", "b"), ("equal", "a")]
    answers: list[tuple[int, int, str]] = []
    export = client.get(f"/api/sessions/{s['id']}/export", headers=admin).json()
    queries = export["queries"]
    for start in (0, 2):
        belief = learner.belief(phi.shape[1], seed=5, mode="traversability").update(phi, answers)
        asked = {frozenset(p) for p in pairs[:start]}
        batch = select_batch(
            phi, belief, 2, acquisition="mutual_information", method="medoids", asked=asked,
            rng=np.random.default_rng([5, start, 1]),
        )  # fmt: skip
        assert [frozenset(p) for p in batch] == pairs[start : start + 2]
        for q, choice in zip(queries[start : start + 2], choices[start // 2], strict=True):
            answers.append((q["a_index"], q["b_index"], choice))


def test_response_times_as_evidence_rebuild_from_the_stored_times(
    client: TestClient,
    body: dict[str, Any],
    label: Callable[..., list[Any]],
    as_answer_weights: Callable[[dict[str, Any]], dict[str, Any]],
) -> None:
    s = _post(client, body, user_model={"response_time": True}).json()
    assert s["learner"]["user_model"]["response_time"] is True
    replies = label(client, s, ["a", "b", "a"])
    client.app.state.runtime.clear_caches()  # type: ignore[attr-defined]
    w = client.get(f"/api/sessions/{s['id']}/weights").json()
    assert as_answer_weights(w) == replies[-1]["weights"]


# ---------------------------------------------------------------------- costmaps
def test_a_costmap_joins_a_thesis_layer_and_a_metres_layer(
    client: TestClient,
    body: dict[str, Any],
    label: Callable[..., list[Any]],
    mission: dict[str, Any],
    world: World,
) -> None:
    trav = _post(client, body, features="thesis").json()
    conc = _post(client, body, mode="concealment", adversary=mission["adversary"]).json()
    assert conc["feature_names"] == [*world.group_names, "relief", "exposed"]
    label(client, trav, ["a", "b"])
    label(client, conc, ["b", "a"])
    r = client.post("/api/costmaps", json={
        "scene_id": body["scene_id"], "adversary": mission["adversary"],
        "traversability": {"session_id": trav["id"]}, "concealment": {"session_id": conc["id"]},
        "context": {"traversability": 0.5, "concealment": 0.5}})  # fmt: skip
    assert r.status_code == 201, r.text
    cm = r.json()
    assert cm["stats"]["features"] == {"traversability": "thesis", "concealment": "metres"}
    assert list(cm["stats"]["weights"]["concealment"]) == conc["feature_names"]
    tw = client.get(f"/api/sessions/{trav['id']}/weights").json()["costmap_weights"]
    cw = client.get(f"/api/sessions/{conc['id']}/weights").json()["costmap_weights"]
    want = build_costmap(
        world,
        traversability=np.array([tw[n] for n in trav["feature_names"]]),
        concealment=np.array([cw[n] for n in conc["feature_names"]]),
        gamma=visibility(world, mission["adversary"]),
        context=(0.5, 0.5),
        features={"traversability": "thesis", "concealment": "metres"},
    )
    got = np.load(io.BytesIO(client.get(f"/api/costmaps/{cm['id']}.npy").content))
    assert np.array_equal(got, want.values)
    plan = client.post("/api/plan", json={"scene_id": body["scene_id"], "start": mission["start"],
                                          "goal": mission["goal"], "costmap_id": cm["id"]})  # fmt: skip
    assert plan.status_code == 200, plan.text
    assert plan.json()["failure"] is None


def test_a_metres_sessions_convergence_starts_at_zero_and_grows_with_answers(
    client: TestClient, body: dict[str, Any], label: Callable[..., list[Any]]
) -> None:
    """Costs are positive, so every sample of a metres belief points the same way a priori:
    its convergence is measured from the prior, not read as collapsed before any answer (the
    labelling page stops a session at 95 %)."""
    s = _post(client, body).json()
    before = client.get(f"/api/sessions/{s['id']}/weights").json()
    assert before["n_answers"] == 0 and before["convergence"] == 0.0
    replies = label(client, s, ["a"] * 6)
    convergence = [r["weights"]["convergence"] for r in replies]
    assert all(0.0 <= c < 0.95 for c in convergence)
    assert convergence[-1] > 0.0
