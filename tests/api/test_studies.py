"""Studies through the API: create, invite in balance, label blind, pool, agree, export.

Every test runs on SQLite and on PostgreSQL (the ``client`` fixture). A study here
is small (4 candidates: 6 pairs; 6 answers each, 2 of them repeats) so that two
annotators always share pairs and the tests stay fast.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Iterator
from datetime import datetime
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.config import Settings
from backend.learning.agreement import krippendorff_alpha, pair_units
from backend.learning.candidates import learner_candidates
from backend.learning.config import LearnerConfig
from backend.learning.pooled import AnnotatorAnswers
from backend.world import World

TARGET = 6
REPEATS = 2


@pytest.fixture
def make_study(
    client: TestClient, scene_id: str, mission: dict[str, list[float]], admin: dict[str, str]
) -> Callable[..., dict[str, Any]]:
    """Create a study (4 candidates, 6 answers, 2 repeats by default); returns the 201 body."""

    def make(**changes: Any) -> dict[str, Any]:
        body: dict[str, Any] = {
            "name": "crossing",
            "scene_id": scene_id,
            "mode": "traversability",
            "start": mission["start"],
            "goal": mission["goal"],
            "n_candidates": 4,
            "target_answers": TARGET,
            "repeats": REPEATS,
            "seed": 5,
        }
        body.update(changes)
        r = client.post("/api/studies", json=body, headers=admin)
        assert r.status_code == 201, r.text
        return dict(r.json())

    return make


def invite(
    client: TestClient, study: dict[str, Any], admin: dict[str, str], *names: str
) -> list[dict[str, Any]]:
    r = client.post(
        f"/api/studies/{study['id']}/invitations", json={"annotators": list(names)}, headers=admin
    )
    assert r.status_code == 201, r.text
    return list(r.json())


Rule = Callable[[int, int], str]


RANKING = (2, 0, 3, 1)


def ranked(a: int, b: int) -> str:
    """A consistent annotator: the candidate ranked higher by one fixed order, whichever side
    it is shown on (the order is not the candidates' own, so both values occur)."""
    return "a" if RANKING.index(a) < RANKING.index(b) else "b"


def always_a(_a: int, _b: int) -> str:
    """An annotator who always clicks the left one: inconsistent on every mirrored repeat."""
    return "a"


def label_by(
    client: TestClient, inv: dict[str, Any], admin: dict[str, str], rule: Rule, n: int = TARGET
) -> None:
    """Answer ``n`` queries of an invitation's session by ``rule`` over candidate indices."""
    sid = inv["session_id"]
    export = client.get(f"/api/sessions/{sid}/export", headers=admin).json()
    index = {c["trajectory_id"]: c["index"] for c in export["candidates"]}
    for _ in range(n):
        q = client.get(f"/api/sessions/{sid}/query").json()
        choice = rule(index[q["a"]["trajectory_id"]], index[q["b"]["trajectory_id"]])
        r = client.post(
            f"/api/sessions/{sid}/answers",
            json={"query_id": q["query_id"], "choice": choice},
            headers={"X-Session-Token": inv["token"]},
        )
        assert r.status_code == 201, r.text


# ---------------------------------------------------------------------- creating
def test_making_a_study_needs_the_admin_token_and_gives_its_summary(
    client: TestClient, scene_id: str, mission: dict[str, list[float]], admin: dict[str, str],
    make_study: Callable[..., dict[str, Any]],
) -> None:  # fmt: skip
    body = {"name": "x", "scene_id": scene_id, "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"]}  # fmt: skip
    r = client.post("/api/studies", json=body)
    assert r.status_code == 401 and "admin" in r.json()["detail"]
    r = client.post("/api/studies", json=body, headers={"Authorization": "Bearer nope"})
    assert r.status_code == 401
    study = make_study()
    assert study["name"] == "crossing" and study["n_candidates"] == 4
    assert study["target_answers"] == TARGET and study["repeats"] == REPEATS
    assert [c["name"] for c in study["conditions"]] == ["default"]
    # The default condition is the default learner (as a session of its own gets).
    assert study["conditions"][0]["acquisition"] == "easy_information"
    assert study["conditions"][0]["feature_kind"] == "metres"
    assert study["n_annotators"] == 0 and study["n_answers"] == 0 and study["progress"] == []
    # Left out, a study repeats 2 earlier pairs per session (and plans 30 answers of 15).
    r = client.post("/api/studies", json={**body, "n_candidates": 4}, headers=admin)
    assert r.status_code == 201, r.text
    assert (r.json()["repeats"], r.json()["target_answers"]) == (2, 30)
    listed = client.get("/api/studies", headers=admin).json()
    assert study["id"] in [s["id"] for s in listed]
    assert client.get(f"/api/studies/{study['id']}", headers=admin).json()["id"] == study["id"]


@pytest.mark.parametrize(
    ("change", "status", "words"),
    [
        ({"mode": "concealment"}, 400, "adversary"),
        ({"start": [-5.0, 3.0]}, 400, "off the map"),
        ({"scene_id": "nope"}, 404, "no scene"),
        ({"conditions": [{"name": "x"}, {"name": "x"}]}, 400, "condition a name of its own"),
        ({"target_answers": 6, "repeats": 3}, 400, "too many"),
        ({"mode": "stealth"}, 422, None),
        ({"n_candidates": 1}, 422, None),
        ({"conditions": [{"name": "x", "acquisition": "guessing"}]}, 422, None),
        ({"conditions": [{"name": "x", "user_model": {"lapse": 2}}]}, 400, "lapse"),
        ({"conditions": [{"name": "x", "user_model": {"rashness": 1}}]}, 400, "rashness"),
    ],
)
def test_a_study_the_domain_refuses_is_a_4xx_with_a_sentence(
    client: TestClient, scene_id: str, mission: dict[str, list[float]], admin: dict[str, str],
    change: dict[str, Any], status: int, words: str | None,
) -> None:  # fmt: skip
    before = len(client.get("/api/studies", headers=admin).json())
    body = {"name": "x", "scene_id": scene_id, "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"], **change}  # fmt: skip
    r = client.post("/api/studies", json=body, headers=admin)
    assert r.status_code == status, r.text
    if words is not None:
        assert words in r.json()["detail"].lower()
    assert len(client.get("/api/studies", headers=admin).json()) == before


def test_a_start_in_an_obstacle_is_refused_by_the_planners_check(
    client: TestClient, scene_id: str, mission: dict[str, list[float]], admin: dict[str, str],
    obstacle_point: list[float],
) -> None:  # fmt: skip
    body = {"name": "x", "scene_id": scene_id, "mode": "traversability",
            "start": obstacle_point, "goal": mission["goal"]}  # fmt: skip
    r = client.post("/api/studies", json=body, headers=admin)
    assert r.status_code == 400 and "start" in r.json()["detail"]


# ---------------------------------------------------------------------- inviting
def test_invitations_assign_conditions_in_balance_and_share_one_candidate_set(
    client: TestClient, admin: dict[str, str], make_study: Callable[..., dict[str, Any]]
) -> None:
    study = make_study(
        conditions=[
            {"name": "mi", "acquisition": "mutual_information"},
            {"name": "random", "acquisition": "random"},
        ]
    )
    first = invite(client, study, admin, "ann", "ben", "cat")
    assert [i["condition"] for i in first] == ["mi", "random", "mi"]
    (dan,) = invite(client, study, admin, "dan")
    assert dan["condition"] == "random"  # the condition with fewest annotators next
    for inv in [*first, dan]:
        assert inv["url"] == f"/label?session={inv['session_id']}&token={inv['token']}"
    points = []
    for inv in [*first, dan]:
        s = client.get(f"/api/sessions/{inv['session_id']}/export", headers=admin).json()
        assert s["session"]["acquisition"] == ("random" if inv["condition"] == "random"
                                               else "mutual_information")  # fmt: skip
        points.append([c["points"] for c in s["candidates"]])
    assert all(p == points[0] for p in points) and len(points[0]) == 4
    summary = client.get(f"/api/studies/{study['id']}", headers=admin).json()
    assert summary["n_annotators"] == 4
    assert {c["name"]: c["n_annotators"] for c in summary["conditions"]} == {"mi": 2, "random": 2}
    assert [p["annotator"] for p in summary["progress"]] == ["ann", "ben", "cat", "dan"]


def test_conditions_may_differ_in_their_learner_and_still_share_the_candidates(
    client: TestClient, admin: dict[str, str], make_study: Callable[..., dict[str, Any]]
) -> None:
    study = make_study(name="learners", conditions=[
        {"name": "metres"}, {"name": "thesis", "features": "thesis"}])  # fmt: skip
    kinds = {c["name"]: c["feature_kind"] for c in study["conditions"]}
    assert kinds == {"metres": "metres", "thesis": "thesis"}
    assert study["features"][-1] == "ungrouped"  # the first condition's (metres) features
    a, b = invite(client, study, admin, "ann", "ben")
    ea, eb = (client.get(f"/api/sessions/{i['session_id']}/export", headers=admin).json()
              for i in (a, b))  # fmt: skip
    assert [c["points"] for c in ea["candidates"]] == [c["points"] for c in eb["candidates"]]
    assert ea["session"]["learner"]["features"] == "metres"
    assert eb["session"]["learner"]["features"] == "thesis"
    assert len(ea["candidates"][0]["features"]) == len(eb["candidates"][0]["features"]) + 1
    label_by(client, a, admin, ranked, n=3)
    label_by(client, b, admin, ranked, n=3)
    w = client.get(f"/api/studies/{study['id']}/weights", headers=admin).json()
    assert w["feature_kind"] == "metres" and w["n_answers"] == 6
    assert set(w["weights"]) == set(w["features"]) == set(study["features"])


def test_a_studys_candidates_hold_its_contrast_pairs(
    client: TestClient,
    admin: dict[str, str],
    make_study: Callable[..., dict[str, Any]],
    world: World,
    mission: dict[str, list[float]],
) -> None:
    # What the pooled model is measured on (bench_study) is what a study shows its annotators.
    study = make_study(name="pairs", n_candidates=8)
    [a] = invite(client, study, admin, "ann")
    shown = client.get(f"/api/sessions/{a['session_id']}/export", headers=admin).json()
    kwargs: dict[str, Any] = {"mode": "traversability", "k": 8, "seed": 5}
    made = learner_candidates(
        world, mission["start"], mission["goal"], LearnerConfig.default(), contrast=True, **kwargs
    )
    plain = learner_candidates(
        world, mission["start"], mission["goal"], LearnerConfig.default(), **kwargs
    )
    features = np.array(
        [[c["features"][n] for n in made.feature_names] for c in shown["candidates"]]
    )
    np.testing.assert_allclose(features, made.features)
    assert not np.allclose(made.features, plain.features)  # the pairs changed the set


def test_invitation_refusals(
    client: TestClient, admin: dict[str, str], make_study: Callable[..., dict[str, Any]]
) -> None:
    study = make_study()
    url = f"/api/studies/{study['id']}/invitations"
    assert client.post(url, json={"annotators": ["x"]}).status_code == 401
    assert client.post(url, json={"annotators": []}, headers=admin).status_code == 422
    r = client.post(url, json={"annotators": ["eve", "eve"]}, headers=admin)
    assert r.status_code == 400 and "more than once" in r.json()["detail"]
    invite(client, study, admin, "eve")
    r = client.post(url, json={"annotators": ["fay", "eve"]}, headers=admin)
    assert r.status_code == 409 and "'eve'" in r.json()["detail"]
    summary = client.get(f"/api/studies/{study['id']}", headers=admin).json()
    assert [p["annotator"] for p in summary["progress"]] == ["eve"]  # fay was not made either
    r = client.post("/api/studies/nope/invitations", json={"annotators": ["x"]}, headers=admin)
    assert r.status_code == 404 and "no study" in r.json()["detail"]


def test_a_study_session_is_blind_repeats_pairs_mirrored_and_ends_at_its_target(
    client: TestClient, admin: dict[str, str], make_study: Callable[..., dict[str, Any]]
) -> None:
    study = make_study(name="blind")
    ann, ben = invite(client, study, admin, "ann", "ben")
    label_by(client, ben, admin, ranked, n=2)
    label_by(client, ann, admin, ranked, n=3)
    mine = client.get(f"/api/sessions/{ann['session_id']}").json()
    assert mine["study"] == {"study_id": study["id"], "name": "blind", "condition": "default",
                             "n_answers": 3, "target_answers": TARGET}  # fmt: skip
    assert "ben" not in str(mine)  # nothing of another annotator
    label_by(client, ann, admin, ranked, n=TARGET - 3)
    r = client.get(f"/api/sessions/{ann['session_id']}/query")
    assert r.status_code == 409 and r.json()["status"] == "complete"
    assert f"{TARGET} answers" in r.json()["detail"]
    queries = client.get(f"/api/sessions/{ann['session_id']}/export", headers=admin).json()[
        "queries"
    ]
    rows = [
        row
        for row in csv.DictReader(
            io.StringIO(client.get(f"/api/studies/{study['id']}/answers.csv", headers=admin).text)
        )  # fmt: skip
        if row["annotator"] == "ann"
    ]
    repeats = [r for r in rows if r["repeat"] == "true"]
    assert len(repeats) == REPEATS and len(rows) == TARGET
    by_id = {q["query_id"]: q for q in queries}
    for r in repeats:
        again, before = by_id[r["query"]], by_id[r["repeat_of"]]
        assert before["index"] < again["index"]
        assert (again["a_index"], again["b_index"]) == (before["b_index"], before["a_index"])
    # The same study's plan again for a session made the same way: deterministic.
    assert sorted(int(r["index"]) for r in repeats) == sorted(
        int(r["index"]) for r in rows if r["repeat"] == "true"
    )


# ---------------------------------------------------------------------- pooled, agreement
def test_weights_agreement_and_curve_of_a_labelled_study(
    client: TestClient, admin: dict[str, str], make_study: Callable[..., dict[str, Any]]
) -> None:
    study = make_study(name="pooled", conditions=[{"name": "mi", "acquisition": "mutual_information"}, {"name": "random",
                                                                   "acquisition": "random"}])  # fmt: skip
    ann, ben, cat = invite(client, study, admin, "ann", "ben", "cat")
    label_by(client, ann, admin, ranked)
    label_by(client, ben, admin, ranked)
    label_by(client, cat, admin, always_a)
    w = client.get(f"/api/studies/{study['id']}/weights", headers=admin).json()
    assert w["mode"] == "traversability" and set(w["mean"]) == set(w["features"])
    assert set(w["std"]) == set(w["features"]) and w["n_annotators"] == 3
    assert w["n_answers"] == 3 * TARGET
    assert set(w["annotators"]) == {"ann", "ben", "cat"}
    for name, inv in (("ann", ann), ("ben", ben), ("cat", cat)):
        a = w["annotators"][name]
        assert a["session_id"] == inv["session_id"] and 0 <= a["reliability"] <= 1
        assert set(a["mean"]) == set(w["features"])
    agreement = client.get(f"/api/studies/{study['id']}/agreement", headers=admin).json()
    assert agreement["consistency"] == {"ann": 1.0, "ben": 1.0, "cat": 0.0}
    assert agreement["n_units"] >= 2
    pair = {(p["a"], p["b"]): p for p in agreement["pairs"]}
    assert pair[("ann", "ben")]["agreement"] == 1.0 and pair[("ann", "ben")]["n_shared"] >= 2
    # The alpha is the core's over the exported answers, first answer per annotator and pair.
    rows = list(csv.DictReader(io.StringIO(
        client.get(f"/api/studies/{study['id']}/answers.csv", headers=admin).text)))  # fmt: skip
    annotators = [
        AnnotatorAnswers.of(
            name,
            [
                (int(r["a_index"]), int(r["b_index"]), r["choice"])
                for r in rows
                if r["annotator"] == name
            ],
        )  # fmt: skip
        for name in ("ann", "ben", "cat")
    ]
    assert agreement["krippendorff_alpha"] == pytest.approx(
        krippendorff_alpha(pair_units(annotators))
    )
    curve = client.get(f"/api/studies/{study['id']}/curve?every=2", headers=admin).json()
    assert set(curve["conditions"]) == {"mi", "random"}
    mi = curve["conditions"]["mi"]
    assert [p["n_answers"] for p in mi] == list(range(2, 2 * TARGET + 1, 2))
    assert set(mi[-1]["mean"]) == set(w["features"])
    # By default a point every tenth of the answers planned (1 annotator x 6 here: each answer).
    default = client.get(f"/api/studies/{study['id']}/curve", headers=admin).json()
    assert [p["n_answers"] for p in default["conditions"]["random"]] == list(range(1, TARGET + 1))
    assert default["conditions"]["mi"][-1] == mi[-1]  # the same fit of the same answers
    summary = client.get(f"/api/studies/{study['id']}", headers=admin).json()
    assert {c["name"]: c["n_answers"] for c in summary["conditions"]} == {
        "mi": 2 * TARGET, "random": TARGET}  # fmt: skip
    assert all(p["complete"] for p in summary["progress"])


def test_two_consistent_annotators_agree_fully(
    client: TestClient, admin: dict[str, str], make_study: Callable[..., dict[str, Any]]
) -> None:
    study = make_study(name="agree")
    ann, ben = invite(client, study, admin, "ann", "ben")
    label_by(client, ann, admin, ranked)
    label_by(client, ben, admin, ranked)
    agreement = client.get(f"/api/studies/{study['id']}/agreement", headers=admin).json()
    assert agreement["krippendorff_alpha"] == pytest.approx(1.0)


def test_a_study_before_any_answer_has_empty_figures(
    client: TestClient, admin: dict[str, str], make_study: Callable[..., dict[str, Any]]
) -> None:
    study = make_study(name="empty")
    invite(client, study, admin, "ann")
    w = client.get(f"/api/studies/{study['id']}/weights", headers=admin).json()
    assert w["n_answers"] == 0 and w["annotators"] == {} and set(w["mean"]) == set(w["features"])
    agreement = client.get(f"/api/studies/{study['id']}/agreement", headers=admin).json()
    assert agreement["krippendorff_alpha"] is None and agreement["consistency"] == {"ann": None}
    text = client.get(f"/api/studies/{study['id']}/answers.csv", headers=admin).text
    assert text.splitlines() == [text.splitlines()[0]]


# ---------------------------------------------------------------------- exports
def test_the_csv_export_has_every_answer_with_its_times(
    client: TestClient, admin: dict[str, str], make_study: Callable[..., dict[str, Any]]
) -> None:
    study = make_study(name="csv")
    ann, ben = invite(client, study, admin, "ann", "ben")
    label_by(client, ann, admin, ranked, n=4)
    label_by(client, ben, admin, always_a, n=2)
    r = client.get(f"/api/studies/{study['id']}/answers.csv", headers=admin)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    header = r.text.splitlines()[0].split(",")
    assert header[:10] == ["study", "condition", "annotator", "session", "query",
                           "trajectories", "choice", "shown_at", "answered_at", "response_ms"]  # fmt: skip
    assert {"index", "repeat", "repeat_of"} <= set(header)
    assert len(rows) == 6 and {r["annotator"] for r in rows} == {"ann", "ben"}
    for row in rows:
        assert row["study"] == study["id"] and row["condition"] == "default"
        shown = datetime.fromisoformat(row["shown_at"])
        answered = datetime.fromisoformat(row["answered_at"])
        assert shown.tzinfo is not None and shown <= answered
        ms = (answered - shown).total_seconds() * 1000
        assert float(row["response_ms"]) == pytest.approx(ms, abs=1.0)
        a, b = (int(v) for v in row["trajectories"].split(";"))
        assert (a, b) == (int(row["a_index"]), int(row["b_index"])) and a != b
    assert [r["choice"] for r in rows if r["annotator"] == "ben"] == ["a", "a"]
    times = [datetime.fromisoformat(r["answered_at"]) for r in rows]
    assert times == sorted(times)  # in the order they were given
    export = client.get(f"/api/studies/{study['id']}/export", headers=admin).json()
    assert export["study"]["id"] == study["id"] and len(export["candidates"]) == 4
    assert [a["query"] for a in export["answers"]] == [r["query"] for r in rows]
    assert export["weights"]["n_answers"] == 6


# ---------------------------------------------------------------------- who may
def test_every_study_endpoint_needs_the_admin_token_and_names_unknown_ids(
    client: TestClient, admin: dict[str, str], make_study: Callable[..., dict[str, Any]]
) -> None:
    study = make_study(name="guarded")
    calls = [("get", ""), ("get", "/weights"), ("get", "/weights/status"), ("get", "/agreement"),
             ("get", "/answers.csv"), ("get", "/export"), ("get", "/curve"),
             ("post", "/invitations"), ("delete", "")]  # fmt: skip
    for method, tail in calls:
        body = {"annotators": ["x"]} if method == "post" else None
        r = client.request(method, f"/api/studies/{study['id']}{tail}", json=body)
        assert r.status_code == 401, (method, tail)
        r = client.request(method, f"/api/studies/nope{tail}", json=body, headers=admin)
        assert r.status_code == 404 and "no study 'nope'" in r.json()["detail"], (method, tail)
    assert client.get("/api/studies").status_code == 401


def test_deleting_a_study_deletes_its_sessions(
    client: TestClient, admin: dict[str, str], make_study: Callable[..., dict[str, Any]]
) -> None:
    study = make_study(name="gone")
    (inv,) = invite(client, study, admin, "ann")
    label_by(client, inv, admin, ranked, n=1)
    assert client.delete(f"/api/studies/{study['id']}", headers=admin).status_code == 204
    assert client.get(f"/api/studies/{study['id']}", headers=admin).status_code == 404
    assert client.get(f"/api/sessions/{inv['session_id']}").status_code == 404


def test_deleting_a_study_session_takes_it_out_of_the_study(
    client: TestClient, admin: dict[str, str], make_study: Callable[..., dict[str, Any]]
) -> None:
    study = make_study(name="one gone")
    ann, ben = invite(client, study, admin, "ann", "ben")
    label_by(client, ann, admin, ranked, n=2)
    assert client.delete(f"/api/sessions/{ann['session_id']}", headers=admin).status_code == 204
    summary = client.get(f"/api/studies/{study['id']}", headers=admin).json()
    assert [p["annotator"] for p in summary["progress"]] == ["ben"] and summary["n_answers"] == 0
    assert invite(client, study, admin, "ann")[0]["annotator"] == "ann"  # may be invited again


def test_a_session_of_its_own_has_no_study(
    make_session: Callable[..., dict[str, Any]], client: TestClient
) -> None:
    s = make_session()
    assert client.get(f"/api/sessions/{s['id']}").json()["study"] is None


@pytest.fixture
def closed_client(client: TestClient) -> Iterator[TestClient]:
    """A second app on the same data dir and database, with open enrolment off and uploads
    for admins only."""
    settings: Settings = client.app.state.runtime.settings  # type: ignore[attr-defined]
    closed = settings.model_copy(update={"open_enrolment": False, "uploads_admin_only": True})
    with TestClient(create_app(closed)) as c:
        yield c


def test_with_open_enrolment_off_only_invitations_make_sessions(
    closed_client: TestClient, client: TestClient, scene_id: str,
    mission: dict[str, list[float]], admin: dict[str, str],
) -> None:  # fmt: skip
    body = {"scene_id": scene_id, "annotator": "walk-in", "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"], "n_candidates": 3}  # fmt: skip
    r = closed_client.post("/api/sessions", json=body)
    assert r.status_code == 403 and "invitation" in r.json()["detail"]
    r = closed_client.post("/api/sessions", json=body, headers={"Authorization": "Bearer nope"})
    assert r.status_code == 401
    assert closed_client.post("/api/sessions", json=body, headers=admin).status_code == 201
    study = closed_client.post(
        "/api/studies",
        json={"name": "closed", "scene_id": scene_id, "mode": "traversability",
              "start": mission["start"], "goal": mission["goal"], "n_candidates": 3},
        headers=admin,
    ).json()  # fmt: skip
    (inv,) = invite(closed_client, study, admin, "invited")
    label_by(closed_client, inv, admin, ranked, n=1)
    files = {"file": ("x.csv", b"x,y\n1,1\n2,2\n")}
    r = closed_client.post(f"/api/scenes/{scene_id}/trajectories", files=files)
    assert r.status_code == 401
    r = closed_client.post(f"/api/scenes/{scene_id}/trajectories", files=files, headers=admin)
    assert r.status_code != 401
    r = closed_client.post("/api/scenes/upload", files={"file": ("x.npz", b"nothing")})
    assert r.status_code == 401
    # With the switch off (the ordinary server), anyone's upload is read, and this one refused.
    r = client.post("/api/scenes/upload", files={"file": ("x.npz", b"nothing")})
    assert r.status_code == 400, r.text
    walk_in = client.post("/api/sessions", json=body)
    assert walk_in.status_code == 201, walk_in.text  # open enrolment on: a link of one's own
    assert client.delete(f"/api/sessions/{walk_in.json()['id']}", headers=admin).status_code == 204


# ---------------------------------------------------------------------- costmaps
def test_a_study_is_a_costmap_layer_and_plans(
    client: TestClient, scene_id: str, mission: dict[str, list[float]], admin: dict[str, str],
    make_study: Callable[..., dict[str, Any]],
) -> None:  # fmt: skip
    # A study of the thesis's learner: its layer is its pooled weights per group.
    thesis = make_study(name="layer", conditions=[{"name": "t", "features": "thesis"}])
    ann, ben = invite(client, thesis, admin, "ann", "ben")
    label_by(client, ann, admin, ranked, n=3)
    label_by(client, ben, admin, ranked, n=3)
    body = {"scene_id": scene_id, "traversability": {"study_id": thesis["id"]},
            "context": {"traversability": 1.0, "concealment": 0.0}}  # fmt: skip
    r = client.post("/api/costmaps", json=body)
    assert r.status_code == 201, r.text
    pooled = client.get(f"/api/studies/{thesis['id']}/weights", headers=admin).json()
    assert pooled["weights"] == pytest.approx(pooled["mean"])
    same = client.post(
        "/api/costmaps", json={**body, "traversability": {"weights": pooled["weights"]}}
    )
    assert same.status_code == 201
    assert (client.get(f"/api/costmaps/{r.json()['id']}.npy").content
            == client.get(f"/api/costmaps/{same.json()['id']}.npy").content)  # fmt: skip
    # The default (metres) learner's study plans with its costs per metre.
    study = make_study(name="metres layer")
    (cat,) = invite(client, study, admin, "cat")
    label_by(client, cat, admin, ranked, n=3)
    body = {**body, "traversability": {"study_id": study["id"]}}
    assert client.post("/api/costmaps", json=body).status_code == 201
    plan = client.post("/api/plan", json={**body, "start": mission["start"],
                                          "goal": mission["goal"]})  # fmt: skip
    assert plan.status_code == 200, plan.text
    assert plan.json()["failure"] is None
    wrong = {**body, "concealment": {"study_id": study["id"]}, "adversary": mission["adversary"],
             "context": {"traversability": 0.5, "concealment": 0.5}}  # fmt: skip
    r = client.post("/api/costmaps", json=wrong)
    assert r.status_code == 400 and "traversability layer" in r.json()["detail"]
    r = client.post("/api/costmaps", json={**body, "traversability": {"study_id": "nope"}})
    assert r.status_code == 404 and "no study" in r.json()["detail"]
    both = {"study_id": study["id"], "session_id": ann["session_id"]}
    assert client.post("/api/costmaps", json={**body, "traversability": both}).status_code == 422


# ---------------------------------------------------------------------- restart
@pytest.fixture(
    scope="module", params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]
)
def restart_database_url(
    request: pytest.FixtureRequest, postgres_schema_factory: Callable[[], str]
) -> str | None:
    """A database of the restart test's own app."""
    return None if request.param == "sqlite" else postgres_schema_factory()


def test_a_restart_keeps_studies_invitations_and_the_pooled_model(
    tmp_path_factory: pytest.TempPathFactory, restart_database_url: str | None,
    make_settings: Callable[..., Settings], mission: dict[str, list[float]],
    admin: dict[str, str],
) -> None:  # fmt: skip
    settings = make_settings(tmp_path_factory.mktemp("study-restart"), restart_database_url)
    with TestClient(create_app(settings)) as c:
        scene = c.get("/api/scenes").json()[0]["id"]
        study = c.post("/api/studies", headers=admin, json={
            "name": "kept", "scene_id": scene, "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"], "n_candidates": 4,
            "target_answers": TARGET, "repeats": REPEATS}).json()  # fmt: skip
        ann, ben = invite(c, study, admin, "ann", "ben")
        label_by(c, ann, admin, ranked, n=3)
        label_by(c, ben, admin, always_a, n=2)
        before = {tail: c.get(f"/api/studies/{study['id']}{tail}", headers=admin).json()
                  for tail in ("", "/weights", "/agreement")}  # fmt: skip
        csv_before = c.get(f"/api/studies/{study['id']}/answers.csv", headers=admin).text
    with TestClient(create_app(settings)) as c:
        for tail, body in before.items():
            assert c.get(f"/api/studies/{study['id']}{tail}", headers=admin).json() == body
        assert c.get(f"/api/studies/{study['id']}/answers.csv", headers=admin).text == csv_before
        # The invitation still labels, repeats and all, to the target.
        label_by(c, ann, admin, ranked, n=TARGET - 3)
        assert c.get(f"/api/sessions/{ann['session_id']}/query").status_code == 409
        agreement = c.get(f"/api/studies/{study['id']}/agreement", headers=admin).json()
        assert agreement["consistency"]["ann"] == 1.0


def test_openapi_describes_every_study_endpoint_with_examples(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    paths = spec["paths"]
    contract = {
        ("post", "/api/studies"), ("get", "/api/studies"), ("get", "/api/studies/{study_id}"),
        ("post", "/api/studies/{study_id}/invitations"), ("get", "/api/studies/{study_id}/weights"),
        ("get", "/api/studies/{study_id}/agreement"), ("get", "/api/studies/{study_id}/answers.csv"),
        ("get", "/api/studies/{study_id}/export"), ("get", "/api/studies/{study_id}/curve"),
        ("delete", "/api/studies/{study_id}"),
    }  # fmt: skip
    assert not {(m, p) for m, p in contract if m not in paths.get(p, {})}
    schemas = spec["components"]["schemas"]
    for name in ("StudyCreate", "InvitationCreate", "StudyPublic", "InvitationPublic",
                 "PooledWeightsPublic", "AgreementPublic", "CurvePublic", "SessionPublic"):  # fmt: skip
        assert schemas[name].get("examples"), name
    assert "study_id" in schemas["LayerSource"]["properties"]
    assert "study" in schemas["SessionPublic"]["properties"]
    assert "403" in paths["/api/sessions"]["post"]["responses"]


def test_a_nul_character_in_a_study_request_is_a_refusal(
    client: TestClient, scene_id: str, mission: dict[str, list[float]], admin: dict[str, str],
    make_study: Callable[..., dict[str, Any]],
) -> None:  # fmt: skip
    # SQLite looks the id up and finds nothing (404); PostgreSQL cannot even compare it (400).
    for tail in ("", "/weights", "/answers.csv"):
        r = client.get(f"/api/studies/a%00b{tail}", headers=admin)
        assert r.status_code in (400, 404) and r.json()["detail"].endswith("."), r.text
    body = {"name": "a\x00b", "scene_id": scene_id, "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"]}  # fmt: skip
    assert client.post("/api/studies", json=body, headers=admin).status_code == 422
    study = make_study(name="nul")
    r = client.post(f"/api/studies/{study['id']}/invitations", json={"annotators": ["a\x00"]},
                    headers=admin)  # fmt: skip
    assert r.status_code == 422
    assert client.get(f"/api/studies/{study['id']}", headers=admin).json()["n_annotators"] == 0


def test_deleting_a_scene_deletes_its_studies(
    client: TestClient, admin: dict[str, str], open_ground: Callable[..., Any]
) -> None:
    from backend.world.demo import demo_world

    scene = client.post("/api/scenes", json={"demo": {"size": 64, "seed": 4}}, headers=admin)
    assert scene.status_code == 201, scene.text
    pts = open_ground(demo_world(seed=4, size=64))
    start, goal = pts[pts.sum(axis=1).argmin()].tolist(), pts[pts.sum(axis=1).argmax()].tolist()
    study = client.post("/api/studies", headers=admin, json={
        "name": "on a scene", "scene_id": scene.json()["id"], "mode": "traversability",
        "start": start, "goal": goal, "n_candidates": 3}).json()  # fmt: skip
    (inv,) = invite(client, study, admin, "ann")
    label_by(client, inv, admin, ranked, n=1)
    assert client.delete(f"/api/scenes/{scene.json()['id']}", headers=admin).status_code == 204
    assert client.get(f"/api/studies/{study['id']}", headers=admin).status_code == 404
    assert client.get(f"/api/sessions/{inv['session_id']}").status_code == 404
    assert study["id"] not in [s["id"] for s in client.get("/api/studies", headers=admin).json()]
