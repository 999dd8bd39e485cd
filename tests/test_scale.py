"""Two real ``stealthnav serve`` processes, each with its own data dir, on one PostgreSQL.

As two hosts would run them: a scene uploaded to one is served by the other
(sessions, costmaps, plans, the 3D scene of a query); a session's queries and
answers alternate between them with the same weights on both, equal to a
replay of the answers; a process killed mid-labelling loses no acknowledged
answer and the other goes on with the session. Belief chain states are shared
through Redis (a key prefix of the test's own) or, without it, the database.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import redis

from backend.learning import LearnerConfig
from backend.services.beliefs import BeliefStep, HeldBeliefs
from backend.world.demo import demo_world
from backend.world.formats import npz_bytes
from tests.e2e.live_server import LiveServer, passable_mission

REDIS_URL = "redis://127.0.0.1:6379/0"
CHOICES = ["a", "b", "equal", "a", "skip", "b", "a"]

pytestmark = [pytest.mark.slow, pytest.mark.postgres]


def _redis_or_skip() -> None:
    try:
        redis.Redis.from_url(REDIS_URL, socket_connect_timeout=2).ping()
    except (redis.RedisError, OSError) as exc:
        pytest.skip(f"No Redis server answers at 127.0.0.1:6379: {exc}")


@pytest.fixture
def redis_env() -> Iterator[dict[str, str]]:
    """The environment sharing chain states through Redis, under a key prefix of our own."""
    _redis_or_skip()
    prefix = f"test-{uuid.uuid4().hex[:12]}:"
    yield {"REDIS_URL": REDIS_URL, "STEALTHNAV_REDIS_PREFIX": prefix}
    client = redis.Redis.from_url(REDIS_URL)
    for key in client.scan_iter(f"{prefix}*"):
        client.delete(key)
    client.close()


@pytest.fixture(params=["redis", "database"])
def sharing_env(request: pytest.FixtureRequest) -> Iterator[dict[str, str]]:
    """The environment choosing where chain states are shared: Redis, or the database."""
    if request.param == "database":
        yield {"STEALTHNAV_BELIEF_SHARING": "database"}
    else:
        yield request.getfixturevalue("redis_env")


@contextmanager
def two_servers(
    tmp_path: Path, url: str, env: dict[str, str]
) -> Iterator[tuple[LiveServer, LiveServer]]:
    """Two servers on one database, each with its own data dir and one belief worker."""
    token = "scale-admin"
    common = {
        "DATABASE_URL": url,
        "STEALTHNAV_DEMO_SIZE": "64",
        "STEALTHNAV_DEMO_SEED": "1",
        "STEALTHNAV_BELIEF_WORKERS": "1",
        **env,
    }
    with ExitStack() as stack:
        # One after the other: the first makes the demo scene, the second finds it.
        first = stack.enter_context(LiveServer(tmp_path / "one", admin_token=token, env=common))
        second = stack.enter_context(LiveServer(tmp_path / "two", admin_token=token, env=common))
        yield first, second


def _replayed(export: dict[str, Any]) -> dict[str, Any]:
    """The belief's summary after the exported answers, replayed here from the prior with the
    session's own learner."""
    session = export["session"]
    names = list(session["feature_names"])
    features = np.array([[c["features"][g] for g in names] for c in export["candidates"]])
    pairs = {q["query_id"]: (q["a_index"], q["b_index"]) for q in export["queries"]}
    answers = tuple((*pairs[a["query_id"]], a["choice"]) for a in export["answers"])
    step = BeliefStep(
        session_id=session["id"],
        features=features,
        answers=answers,
        seed=session["seed"],
        group_names=tuple(names),
        learner=LearnerConfig.from_dict(session["learner"]),
        mode=session["mode"],
    )
    return HeldBeliefs().run(step).summary


def _answer(api: httpx.Client, s: dict[str, Any], query_id: str, choice: str) -> httpx.Response:
    return api.post(
        f"/api/sessions/{s['id']}/answers",
        json={"query_id": query_id, "choice": choice},
        headers={"X-Session-Token": s["token"]},
    )


def _same_weights(weights: dict[str, Any], summary: dict[str, Any]) -> bool:
    return (
        weights["mean"] == summary["mean"]
        and weights["std"] == summary["std"]
        and weights["n_answers"] == summary["n_answers"]
    )


def test_two_processes_serve_each_others_scenes_sessions_costmaps_and_plans(
    tmp_path: Path, postgres_schema_factory: Callable[[], str], sharing_env: dict[str, str]
) -> None:
    with two_servers(tmp_path, postgres_schema_factory(), sharing_env) as (one, two):
        with one.client() as a, two.client() as b:
            upload = a.post(
                "/api/scenes/upload",
                files={"file": ("hills.npz", npz_bytes(demo_world(seed=2, size=64)))},
                data={"name": "hills"},
            )
            assert upload.status_code == 201, upload.text
            scene = upload.json()
            assert b.get(f"/api/scenes/{scene['id']}").json() == scene
            assert b.get(f"/api/scenes/{scene['id']}/map.png").content == (
                a.get(f"/api/scenes/{scene['id']}/map.png").content
            )
            mission = passable_mission(b, scene)  # plans on the second
            r = b.post("/api/sessions", json={
                "scene_id": scene["id"], "annotator": "two hosts", "mode": "traversability",
                "start": mission["start"], "goal": mission["goal"], "n_candidates": 8, "seed": 4,
            })  # fmt: skip
            assert r.status_code == 201, r.text
            s = r.json()
            apis = [a, b]
            for k, choice in enumerate(CHOICES):  # the pair from one, the answer to the other
                q = apis[k % 2].get(f"/api/sessions/{s['id']}/query").json()
                reply = _answer(apis[(k + 1) % 2], s, q["query_id"], choice)
                assert reply.status_code == 201, reply.text
            weights = [api.get(f"/api/sessions/{s['id']}/weights").json() for api in apis]
            assert weights[0] == weights[1]
            export = a.get(f"/api/sessions/{s['id']}/export").json()
            assert len(export["answers"]) == len(CHOICES)
            last = export["answers"][-1]["weights"]  # an answer's weights: the endpoint's part
            assert last == {k: weights[0][k] for k in last}
            assert _same_weights(weights[0], _replayed(export))
            if "STEALTHNAV_REDIS_PREFIX" in sharing_env:  # each answer's chain state is there
                client = redis.Redis.from_url(REDIS_URL)
                prefix = sharing_env["STEALTHNAV_REDIS_PREFIX"]
                pattern = f"{prefix}chain:{s['id']}:*"
                assert len(list(client.scan_iter(pattern))) >= len(CHOICES) - CHOICES.count("skip")
                # ... each step's result (its next pair), and the answers the session has.
                assert len(list(client.scan_iter(f"{prefix}step:{s['id']}:*"))) >= len(CHOICES)
                assert client.get(f"{prefix}answered:{s['id']}") == str(len(CHOICES)).encode()
                client.close()

            costmap = a.post("/api/costmaps", json={
                "scene_id": scene["id"], "traversability": {"session_id": s["id"]},
                "context": {"traversability": 1.0, "concealment": 0.0},
            })  # fmt: skip
            assert costmap.status_code == 201, costmap.text
            cid = costmap.json()["id"]
            assert (
                b.get(f"/api/costmaps/{cid}.npy").content
                == a.get(f"/api/costmaps/{cid}.npy").content
            )
            plans = [
                api.post("/api/plan", json={"scene_id": scene["id"], "costmap_id": cid, **mission})
                for api in (b, a)
            ]
            assert plans[0].status_code == 200, plans[0].text
            assert plans[0].json()["path"] == plans[1].json()["path"] and plans[0].json()["path"]

            q = a.get(f"/api/sessions/{s['id']}/query").json()
            scene_3d = b.get(f"/api/queries/{q['query_id']}/scene.viser")
            assert scene_3d.status_code == 200 and len(scene_3d.content) > 1000


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # ended meanwhile
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pids: list[int]) -> list[int]:
    return [p for p in pids if Path(f"/proc/{p}").exists()]


def test_a_killed_process_loses_no_acknowledged_answer_and_the_other_goes_on(
    tmp_path: Path, postgres_schema_factory: Callable[[], str], redis_env: dict[str, str]
) -> None:
    with two_servers(tmp_path, postgres_schema_factory(), redis_env) as (one, two):
        with one.client() as a, two.client() as b:
            scene = b.get("/api/scenes").json()[0]
            mission = passable_mission(b, scene)
            s = a.post("/api/sessions", json={
                "scene_id": scene["id"], "annotator": "killed", "mode": "traversability",
                "start": mission["start"], "goal": mission["goal"], "n_candidates": 8, "seed": 6,
            }).json()  # fmt: skip
            acknowledged = []
            for choice in CHOICES[:3]:
                q = a.get(f"/api/sessions/{s['id']}/query").json()
                reply = _answer(a, s, q["query_id"], choice)
                assert reply.status_code == 201, reply.text
                acknowledged.append(reply.json()["answer_id"])

            # An answer in flight when the first process is killed: acknowledged or not.
            q = a.get(f"/api/sessions/{s['id']}/query").json()
            in_flight: list[httpx.Response] = []

            def send() -> None:
                try:
                    in_flight.append(_answer(a, s, q["query_id"], "b"))
                except httpx.HTTPError:
                    pass  # the connection died with the process

            sender = threading.Thread(target=send)
            sender.start()
            threading.Event().wait(0.05)
            assert one.process is not None
            workers = _children(one.process.pid)
            assert workers, "the server has its belief workers"
            one.process.kill()  # SIGKILL: no shutdown, no flush
            one.process.wait(timeout=10)
            sender.join(timeout=30)
            if in_flight and in_flight[0].status_code == 201:
                acknowledged.append(in_flight[0].json()["answer_id"])

            stored = [
                x["answer_id"] for x in b.get(f"/api/sessions/{s['id']}/export").json()["answers"]
            ]
            assert set(acknowledged) <= set(stored)
            for choice in CHOICES[3:]:  # the second process goes on with the session
                q = b.get(f"/api/sessions/{s['id']}/query").json()
                reply = _answer(b, s, q["query_id"], choice)
                assert reply.status_code == 201, reply.text
            export = b.get(f"/api/sessions/{s['id']}/export").json()
            assert len(export["answers"]) == len(stored) + len(CHOICES) - 3
            # The killed server's workers end with it, not left running for good.
            deadline = time.monotonic() + 15.0
            while _alive(workers) and time.monotonic() < deadline:
                time.sleep(0.2)
            assert not _alive(workers), f"workers {_alive(workers)} outlived their server"
            assert _same_weights(
                b.get(f"/api/sessions/{s['id']}/weights").json(), _replayed(export)
            )
