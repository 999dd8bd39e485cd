"""Studies under load, through a real server: fits off the request path, invitations at once.

One uvicorn server per database (SQLite and PostgreSQL), in a thread of this
process, answers real HTTP requests from many threads at once; its fits run in
one fit worker process, as in production. The test reaches into the server's
runtime only to watch its fit pool (no request asks for those fits) and to
occupy it with a long fit.
"""

from __future__ import annotations

import socket
import threading
import time
import uuid
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import httpx
import numpy as np
import pytest
import redis
import uvicorn
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.config import Settings
from backend.learning.pooled import pooled_curve
from backend.services import metrics
from backend.services.fits import PooledFit
from backend.services.runtime import Runtime
from backend.services.studies import CHOICE_CODES, pooling_config
from backend.store.repositories import StudyRepository

TARGET = 6

# One server per database for the module (each starts its fit processes): its tests go to one
# test process (make test uses loadgroup), which starts each server once.
pytestmark = pytest.mark.xdist_group("study_fits")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Server:
    url: str
    runtime: Runtime
    admin: dict[str, str]
    scene_id: str
    mission: dict[str, list[float]]

    def client(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, timeout=120)

    def study(self, api: httpx.Client, name: str, **changes: Any) -> dict[str, Any]:
        body = {"name": name, "scene_id": self.scene_id, "mode": "traversability",
                "start": self.mission["start"], "goal": self.mission["goal"],
                "n_candidates": 4, "target_answers": TARGET, "repeats": 2, "seed": 3,
                **changes}  # fmt: skip
        r = api.post("/api/studies", json=body, headers=self.admin)
        assert r.status_code == 201, r.text
        return dict(r.json())

    def invite(self, api: httpx.Client, study: dict[str, Any], *names: str) -> list[Any]:
        r = api.post(f"/api/studies/{study['id']}/invitations",
                     json={"annotators": list(names)}, headers=self.admin)  # fmt: skip
        assert r.status_code == 201, r.text
        return list(r.json())

    def label(self, api: httpx.Client, inv: dict[str, Any], n: int) -> None:
        """Answer ``n`` queries of an invitation's session, always the left one."""
        sid = inv["session_id"]
        for _ in range(n):
            q = api.get(f"/api/sessions/{sid}/query").json()
            r = api.post(f"/api/sessions/{sid}/answers",
                         json={"query_id": q["query_id"], "choice": "a"},
                         headers={"X-Session-Token": inv["token"]})  # fmt: skip
            assert r.status_code == 201, r.text

    def idle(self, timeout_s: float = 180.0) -> None:
        """Wait until the fit pool has nothing queued or running, no answer's refresh either
        (bounded)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            state = self.runtime.fits.state()
            if state.running == state.queued == state.refreshing == 0:
                return
            time.sleep(0.05)
        raise AssertionError(f"The fit pool is still busy after {timeout_s} s: {state}")


@pytest.fixture(
    scope="module", params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]
)
def fits_database_url(
    request: pytest.FixtureRequest, postgres_schema_factory: Callable[[], str]
) -> str | None:
    return None if request.param == "sqlite" else postgres_schema_factory()


@pytest.fixture(scope="module")
def server(
    tmp_path_factory: pytest.TempPathFactory, fits_database_url: str | None,
    make_settings: Callable[..., Settings], mission: dict[str, list[float]],
    admin: dict[str, str],
) -> Iterator[Server]:  # fmt: skip
    settings = make_settings(
        tmp_path_factory.mktemp("fits"), fits_database_url, study_fit_workers=1
    )
    app = create_app(settings)
    port = _free_port()
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_config=None, access_log=False)
    served = uvicorn.Server(config)
    thread = threading.Thread(target=served.run, name="uvicorn", daemon=True)
    thread.start()
    deadline = time.monotonic() + 120
    while not served.started:
        assert thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.05)
    url = f"http://127.0.0.1:{port}"
    scene_id = httpx.get(f"{url}/api/scenes").json()[0]["id"]
    try:
        yield Server(url, app.state.runtime, admin, scene_id, mission)
    finally:
        served.should_exit = True
        thread.join(timeout=60)


# ---------------------------------------------------------------------- fits
def test_an_answer_makes_its_studys_fits_ready_without_a_request(server: Server) -> None:
    with server.client() as api:
        # Two conditions: each one's curve points are fits of some of the answers.
        study = server.study(api, "unasked", conditions=[{"name": "one"}, {"name": "two"}])
        ann, bob = server.invite(api, study, "ann", "bob")
        done = server.runtime.fits.state().done
        server.label(api, ann, 3)
        server.label(api, bob, 2)
        server.idle()  # nothing here asks for the weights or the curve
        assert server.runtime.fits.state().done > done
        cached = server.runtime.studies.keys()
        assert any(k[:2] == ("curve", study["id"]) and len(k[2]) == 2 for k in cached), cached
        status = api.get(f"/api/studies/{study['id']}/weights/status", headers=server.admin)
        assert status.json() == {"ready": True, "n_answers": 5, "message": None}
        began = time.monotonic()
        w = api.get(f"/api/studies/{study['id']}/weights", headers=server.admin).json()
        assert w["n_answers"] == 5 and time.monotonic() - began < 5.0  # read, not fitted
        metrics = api.get("/api/metrics").text
        assert 'stealthnav_study_fits_total{kind="pooled"}' in metrics
        assert 'stealthnav_study_fits_total{kind="curve"}' in metrics
        assert "stealthnav_study_fit_queue_depth 0.0" in metrics


def test_the_newest_curve_point_of_every_answer_is_the_weights_own_fit(server: Server) -> None:
    with server.client() as api:
        study = server.study(api, "one fit", seed=5)
        ann, bob = server.invite(api, study, "ann", "bob")
        server.idle()
        curve_fits = metrics.STUDY_FITS.value(kind="curve")
        # Bob, invited second, answers first: the fit takes the annotators as the curve does.
        for inv in (bob, bob, ann, ann, bob):
            server.label(api, inv, 1)
            server.idle()  # each answer's fits made, none superseded
        # Every answer's newest curve point was its weights' fit: no fit of its own.
        assert metrics.STUDY_FITS.value(kind="curve") == curve_fits
        done = server.runtime.fits.state().done
        base = f"/api/studies/{study['id']}"
        weights = api.get(f"{base}/weights", headers=server.admin).json()
        curve = api.get(f"{base}/curve", headers=server.admin).json()
        # Both are read, the earlier points too (each the weights of its time): nothing fitted.
        assert server.runtime.fits.state().done == done
        assert [p["n_answers"] for p in curve["conditions"]["default"]] == [2, 4, 5]
        last = curve["conditions"]["default"][-1]
        assert last["n_answers"] == weights["n_answers"] == 5
        assert (last["mean"], last["std"]) == (weights["mean"], weights["std"])
        # ... and it is the curve point a fit of its own gives: the pooled curve over the
        # exported answers in the order given, with the study's candidates and learner.
        export = api.get(f"{base}/export", headers=server.admin).json()
        names = export["weights"]["features"]
        features = np.array([[c["features"][n] for n in names] for c in export["candidates"]])
        timeline = [(a["annotator"], a["a_index"], a["b_index"], CHOICE_CODES[a["choice"]])
                    for a in export["answers"] if a["choice"] in CHOICE_CODES]  # fmt: skip
        with server.runtime.session_factory() as db:
            config = pooling_config(StudyRepository(db).conditions(study["id"]))
        own = pooled_curve(features, timeline, config, seed=5, every=len(timeline),
                           mode="traversability")[-1]  # fmt: skip
        assert last["mean"] == dict(zip(names, own.mean.tolist(), strict=True))
        assert last["std"] == dict(zip(names, own.std.tolist(), strict=True))


def test_requests_are_served_while_a_long_fit_runs_and_weights_await_theirs(
    server: Server, pooled_fit_of: Callable[..., PooledFit]
) -> None:
    with server.client() as api:
        study = server.study(api, "busy")
        (ann,) = server.invite(api, study, "ann")
        server.idle()
        # The one fit worker is taken by a fit of 400 answers: this study's fits wait behind it.
        occupied = server.runtime.fits.model(
            ("long", study["id"]), lambda: pooled_fit_of(10, 40), ("long",)
        )
        server.label(api, ann, 4)
        status = api.get(f"/api/studies/{study['id']}/weights/status", headers=server.admin)
        assert status.status_code == 200
        assert status.json() == {"ready": False, "n_answers": 4,
                                 "message": "Updating the pooled weights to 4 answers..."}  # fmt: skip
        got: dict[str, Any] = {}

        def read_weights() -> None:
            with server.client() as own:
                got["weights"] = own.get(
                    f"/api/studies/{study['id']}/weights", headers=server.admin
                ).json()

        waiting = threading.Thread(target=read_weights)
        waiting.start()
        slowest, answered_during = 0.0, 0
        while not occupied.done():
            began = time.monotonic()
            assert api.get("/api/health").status_code == 200
            slowest = max(slowest, time.monotonic() - began)
            answered_during += not occupied.done()
            time.sleep(0.05)
        waiting.join(timeout=300)
        assert answered_during >= 3, "the long fit ended before the server was asked anything"
        assert slowest < 1.0, f"/api/health took {slowest:.2f} s while a fit ran"
        during = got["weights"]
        assert during["n_answers"] == 4
        server.idle()
        server.runtime.clear_caches()  # as a restart: the next read is a cold fit
        cold = api.get(f"/api/studies/{study['id']}/weights", headers=server.admin).json()
        assert during == cold


# ---------------------------------------------------------------------- invitations at once
def test_invitations_at_the_same_instant_all_succeed_with_their_own_numbers(
    server: Server,
) -> None:
    with server.client() as api:
        study = server.study(api, "rush", conditions=[{"name": "one"}, {"name": "two"}])
    names = [f"annotator {k}" for k in range(10)]
    start = threading.Barrier(len(names))
    answers: dict[str, httpx.Response] = {}

    def invite(name: str) -> None:
        with server.client() as own:
            start.wait()
            answers[name] = own.post(f"/api/studies/{study['id']}/invitations",
                                     json={"annotators": [name]}, headers=server.admin)  # fmt: skip

    threads = [threading.Thread(target=invite, args=(n,)) for n in names]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert {n: r.status_code for n, r in answers.items()} == dict.fromkeys(names, 201), [
        r.text for r in answers.values() if r.status_code != 201
    ]
    made = [r.json()[0] for r in answers.values()]
    assert Counter(m["condition"] for m in made) == {"one": 5, "two": 5}
    with server.client() as api:
        seeds = [
            api.get(f"/api/sessions/{m['session_id']}", headers=server.admin).json()["seed"]
            for m in made
        ]
        # A session's seed is the study's plus one plus its invitation's number.
        assert sorted(seeds) == [3 + 1 + k for k in range(len(names))]
        summary = api.get(f"/api/studies/{study['id']}", headers=server.admin).json()
    assert {c["name"]: c["n_annotators"] for c in summary["conditions"]} == {"one": 5, "two": 5}
    assert len({p["session_id"] for p in summary["progress"]}) == len(names)


# ---------------------------------------------------------------------- several processes
REDIS_URL = "redis://127.0.0.1:6379/0"


def test_a_second_process_takes_the_first_ones_fit_from_redis(
    tmp_path_factory: pytest.TempPathFactory, make_settings: Callable[..., Settings],
    mission: dict[str, list[float]], admin: dict[str, str],
) -> None:  # fmt: skip
    try:
        redis.Redis.from_url(REDIS_URL, socket_connect_timeout=2).ping()
    except (redis.RedisError, OSError) as exc:
        pytest.skip(f"No Redis answers at {REDIS_URL}: {exc}")
    prefix = f"test-fits-{uuid.uuid4().hex[:8]}:"
    settings = make_settings(tmp_path_factory.mktemp("shared-fits"), None, redis_url=REDIS_URL,
                             redis_prefix=prefix, study_fit_workers=0)  # fmt: skip
    try:
        with TestClient(create_app(settings)) as first:
            scene = first.get("/api/scenes").json()[0]["id"]
            study = first.post("/api/studies", headers=admin, json={
                "name": "shared", "scene_id": scene, "mode": "traversability",
                "start": mission["start"], "goal": mission["goal"], "n_candidates": 4,
                "target_answers": TARGET, "repeats": 0}).json()  # fmt: skip
            (inv,) = first.post(f"/api/studies/{study['id']}/invitations",
                                json={"annotators": ["ann"]}, headers=admin).json()  # fmt: skip
            for _ in range(3):
                q = first.get(f"/api/sessions/{inv['session_id']}/query").json()
                first.post(f"/api/sessions/{inv['session_id']}/answers",
                           json={"query_id": q["query_id"], "choice": "b"},
                           headers={"X-Session-Token": inv["token"]}).raise_for_status()  # fmt: skip
            made = first.get(f"/api/studies/{study['id']}/weights", headers=admin).json()
        # Another server process over the same database and Redis: it fits nothing itself.
        with TestClient(create_app(settings)) as second:
            runtime = second.app.state.runtime  # type: ignore[attr-defined]
            status = second.get(f"/api/studies/{study['id']}/weights/status", headers=admin)
            taken = second.get(f"/api/studies/{study['id']}/weights", headers=admin).json()
            assert taken == made
            assert runtime.fits.shared_hits >= 1 and runtime.fits.state().done == 0
            assert status.json() == {"ready": True, "n_answers": 3, "message": None}
    finally:
        client = redis.Redis.from_url(REDIS_URL)
        for key in client.scan_iter(f"{prefix}*"):
            client.delete(key)
        client.close()
