"""The service under realistic load, on one process and on two processes as two hosts run them.

Fifty simulated annotators (httpx, async, one task each, loopback only), each in a
session of its own with 15 candidates on the 256 x 256 demo world, think 2..6 s per
pair and then press a key: the answer is posted and the next pair fetched. The
figure is keypress-to-next-pair, POST .../answers + GET .../query, p50 and p95 over
every keypress of a configuration's fixed time (``LOAD_SECONDS``, 75 s by default).

The annotators are people as ``stealthnav simulate-study`` runs them
(:class:`backend.cli.SimulatedAnnotator`): each judges the two whole paths shown by
their length and terrain under one set of true terrain costs, with noise of their
own, slips, and "about equal" where the paths are too alike to tell apart. A last
line runs one process with annotators pressing a, b, "equal" or skip at random
instead, for comparison: answers that contradict each other are the sampler's
hardest case (its short run rarely does), so that line shows the cost of the worst
annotators, not of a study's.

Configurations, each on a fresh PostgreSQL schema (127.0.0.1:5432, database ``test``)
and, where used, a Redis key prefix of its own (127.0.0.1:6379):

- one process (Redis sharing, as a deployment runs it);
- two processes with separate data dirs on that one database, every request sent
  to the next process in turn (a round-robin proxy: an annotator's answer and next
  query land on either process), belief chain states shared through Redis;
- the same two processes sharing chain states through the database instead;
- the same two processes sharing nothing (each belief not held is replayed from the
  answers: the behaviour before chain states were shared), for comparison.

Printed per configuration: p50 / p95, keypresses, errors (any non-2xx or failed
request) and answers lost (acknowledged with 201 but missing from the session's
export afterwards); targets: p95 <= 150 ms on one process, two processes' p95 no
more than 1.2x one process's, for two processes as a deployment of several hosts
runs them: on one PostgreSQL with Redis as the cache between them (the compose
file's). Sharing through the database is the fallback where there is no Redis,
measured beside it as sharing nothing is. The machine's load average is printed beside them,
and the CPU time the server processes (with their belief workers) spent per
keypress: on a shared, loaded machine the latencies follow the load, while the
CPU per keypress says what each configuration costs, whatever else runs. Below
each line, the share of answers whose step the process taking them had worked
out ahead (speculation; the rest are computed when they come, or read from the
other process's work).
"""

from __future__ import annotations

import asyncio
import os
import random
import statistics
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import httpx  # noqa: E402
import numpy as np  # noqa: E402
import psycopg  # noqa: E402
import redis  # noqa: E402

from backend.cli import SimulatedAnnotator, load_world_arg  # noqa: E402
from backend.learning.alignment import unit_weights  # noqa: E402
from benchmarks.common import verdict  # noqa: E402
from tests.e2e.live_server import LiveServer, passable_mission  # noqa: E402

ANNOTATORS = 50
CANDIDATES = 15
THINK_S = (2.0, 6.0)
SECONDS = float(os.environ.get("LOAD_SECONDS", "75"))
TARGET_P95_MS = 150.0
TWO_OVER_ONE = 1.2
POSTGRES = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
REDIS_URL = "redis://127.0.0.1:6379/0"
TOKEN = "bench-load-admin"
CHOICES = ("a", "b", "a", "b", "equal", "skip")
"""The random presser's keys (the comparison line)."""
TRUE_SEED = 7
"""Seeds the annotators' true terrain costs (one set for all, as one team's robot has)."""


@dataclass
class Tally:
    """What the annotators saw in one configuration."""

    keypress_ms: list[float] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    acknowledged: dict[str, set[str]] = field(default_factory=dict)
    """Answer ids taken with 201, by session."""


class RoundRobin:
    """Every request to the next server in turn, as a round-robin proxy sends them."""

    def __init__(self, clients: list[httpx.AsyncClient]) -> None:
        self.clients = clients
        self._next = 0

    def __call__(self) -> httpx.AsyncClient:
        client = self.clients[self._next % len(self.clients)]
        self._next += 1
        return client


async def annotate(
    pick: RoundRobin,
    session: dict[str, Any],
    person: SimulatedAnnotator | None,
    deadline: float,
    rng: random.Random,
    tally: Tally,
) -> None:
    """One annotator: look at the pair, press a key (the ``person``'s choice, or at random
    without one), until the time is up."""
    sid = session["id"]
    headers = {"X-Session-Token": session["token"]}
    acked = tally.acknowledged.setdefault(sid, set())
    await asyncio.sleep(rng.uniform(*THINK_S))  # pages are opened at different moments
    r = await pick().get(f"/api/sessions/{sid}/query")
    if r.status_code != 200:
        tally.errors.append(f"first query {r.status_code}: {r.text[:120]}")
        return
    query = r.json()
    while True:
        await asyncio.sleep(rng.uniform(*THINK_S))
        if time.monotonic() > deadline:
            return
        choice = rng.choice(CHOICES) if person is None else person.choose(query)
        body = {"query_id": query["query_id"], "choice": choice}
        t0 = time.perf_counter()
        try:
            answer = await pick().post(f"/api/sessions/{sid}/answers", json=body, headers=headers)
            if answer.status_code != 201:
                tally.errors.append(f"answer {answer.status_code}: {answer.text[:120]}")
                return
            acked.add(answer.json()["answer_id"])
            nxt = await pick().get(f"/api/sessions/{sid}/query")
        except httpx.HTTPError as exc:
            where = f"{exc.request.method} {exc.request.url.path}" if exc.request else "?"
            tally.errors.append(f"{type(exc).__name__} on {where}: {exc}")
            return
        if nxt.status_code == 409:  # every pair asked: the session is complete
            tally.keypress_ms.append((time.perf_counter() - t0) * 1000.0)
            return
        if nxt.status_code != 200:
            tally.errors.append(f"query {nxt.status_code}: {nxt.text[:120]}")
            return
        tally.keypress_ms.append((time.perf_counter() - t0) * 1000.0)
        query = nxt.json()


async def run_load(
    urls: list[str], sessions: list[dict[str, Any]], people: list[SimulatedAnnotator] | None
) -> Tally:
    tally = Tally()
    # Idle connections are dropped before uvicorn's 5 s keep-alive ends: reusing one the server
    # is closing at that moment fails the request (a proxy's upstream keep-alive does the same).
    limits = httpx.Limits(
        max_connections=ANNOTATORS, max_keepalive_connections=ANNOTATORS, keepalive_expiry=2.0
    )
    clients = [httpx.AsyncClient(base_url=u, timeout=60.0, limits=limits) for u in urls]
    try:
        pick = RoundRobin(clients)
        deadline = time.monotonic() + SECONDS
        await asyncio.gather(
            *(
                annotate(
                    pick,
                    s,
                    None if people is None else people[k],
                    deadline,
                    random.Random(k),
                    tally,
                )
                for k, s in enumerate(sessions)
            )  # fmt: skip
        )
    finally:
        for c in clients:
            await c.aclose()
    return tally


@contextmanager
def database() -> Iterator[str]:
    """A fresh PostgreSQL schema, dropped afterwards."""
    schema = f"bench_{uuid.uuid4().hex[:12]}"
    with psycopg.connect("host=127.0.0.1 port=5432 user=postgres dbname=test") as conn:
        conn.execute(f'CREATE SCHEMA "{schema}"')
    try:
        yield f"{POSTGRES}?options=-csearch_path%3D{schema}"
    finally:
        with psycopg.connect("host=127.0.0.1 port=5432 user=postgres dbname=test") as conn:
            conn.execute(f'DROP SCHEMA IF EXISTS "{schema}" CASCADE')


@contextmanager
def redis_prefix() -> Iterator[str]:
    prefix = f"bench-{uuid.uuid4().hex[:12]}:"
    try:
        yield prefix
    finally:
        client = redis.Redis.from_url(REDIS_URL)
        for key in client.scan_iter(f"{prefix}*"):
            client.delete(key)
        client.close()


def make_sessions(api: httpx.Client, scene: dict[str, Any]) -> list[dict[str, Any]]:
    mission = passable_mission(api, scene)
    out = []
    for k in range(ANNOTATORS):
        body = {
            "scene_id": scene["id"],
            "annotator": f"annotator {k}",
            "mode": "traversability",
            "start": mission["start"],
            "goal": mission["goal"],
            "n_candidates": CANDIDATES,
            "seed": k,
        }
        out.append(api.post("/api/sessions", json=body).raise_for_status().json())
    return out


def make_people(scene: dict[str, Any], sessions: list[dict[str, Any]]) -> list[SimulatedAnnotator]:
    """A person-like annotator for each session, all judging by one set of true costs."""
    world = load_world_arg("demo")  # the server's demo world, as its scene says
    if scene.get("fingerprint") != world.fingerprint:
        raise RuntimeError("The served scene is not the default demo world the annotators know.")
    true = unit_weights(
        np.random.default_rng(TRUE_SEED).standard_normal(len(world.group_names)), "traversability"
    )
    return [
        SimulatedAnnotator.make(
            world,
            s["start"],
            s["goal"],
            true,
            {"session_id": s["id"], "token": s["token"]},
            careless=False,
            seed=k,
        )  # fmt: skip
        for k, s in enumerate(sessions)
    ]


def lost_answers(api: httpx.Client, tally: Tally) -> int:
    lost = 0
    for sid, acked in tally.acknowledged.items():
        export = api.get(f"/api/sessions/{sid}/export").raise_for_status().json()
        lost += len(acked - {a["answer_id"] for a in export["answers"]})
    return lost


def cpu_seconds(pids: list[int]) -> float:
    """User + system CPU seconds of these processes and their children so far (Linux /proc)."""
    total = 0.0
    tick = os.sysconf("SC_CLK_TCK")
    seen = set()
    todo = list(pids)
    while todo:
        pid = todo.pop()
        if pid in seen:
            continue
        seen.add(pid)
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / tick
            # Every thread's children: the belief workers are started from a worker thread.
            children = [
                c for task in Path(f"/proc/{pid}/task").iterdir()
                for c in (task / "children").read_text().split()
            ]  # fmt: skip
        except OSError:
            continue  # gone meanwhile
        todo.extend(int(c) for c in children)
    return total


def counter(servers: list[LiveServer], name: str) -> float:
    """The sum over the servers of one counter of ``GET /api/metrics``."""
    total = 0.0
    for server in servers:
        with server.client() as api:
            for line in api.get("/api/metrics").raise_for_status().text.splitlines():
                if line.startswith(name):
                    total += float(line.split()[-1])
    return total


def configuration(
    processes: int, sharing: str, people: bool = True
) -> tuple[Tally, int, float, tuple[float, float], float, float]:
    """Run the load on ``processes`` servers sharing chain states by ``sharing``, by person-like
    annotators (or random pressers); return what the annotators saw, the answers lost, the
    setup time, the load averages, the servers' CPU seconds and the share of answers a result
    worked out ahead answered."""
    with ExitStack() as stack:
        tmp = Path(stack.enter_context(tempfile.TemporaryDirectory()))
        env = {
            "DATABASE_URL": stack.enter_context(database()),
            "STEALTHNAV_BELIEF_SHARING": sharing,
        }
        if sharing == "redis":
            env |= {
                "REDIS_URL": REDIS_URL,
                "STEALTHNAV_REDIS_PREFIX": stack.enter_context(redis_prefix()),
            }
        servers = [
            stack.enter_context(LiveServer(tmp / f"host{k}", admin_token=TOKEN, env=env))
            for k in range(processes)
        ]
        api = stack.enter_context(servers[0].client())
        scene = api.get("/api/scenes").raise_for_status().json()[0]
        t0 = time.perf_counter()
        sessions = make_sessions(api, scene)
        setup_s = time.perf_counter() - t0
        annotators = make_people(scene, sessions) if people else None
        pids = [s.process.pid for s in servers if s.process is not None]
        load_before, cpu_before = os.getloadavg()[0], cpu_seconds(pids)
        hits_before = counter(servers, "stealthnav_speculation_hits_total")
        tally = asyncio.run(run_load([s.url for s in servers], sessions, annotators))
        load_after, cpu = os.getloadavg()[0], cpu_seconds(pids) - cpu_before
        hits = counter(servers, "stealthnav_speculation_hits_total") - hits_before
        hit_share = hits / max(len(tally.keypress_ms), 1)
        return tally, lost_answers(api, tally), setup_s, (load_before, load_after), cpu, hit_share


def percentile(values: list[float], q: float) -> float:
    return (
        statistics.quantiles(values, n=100, method="inclusive")[q - 1]
        if len(values) > 1
        else float("nan")
    )


def main() -> int:
    try:
        psycopg.connect(
            "host=127.0.0.1 port=5432 user=postgres dbname=test", connect_timeout=3
        ).close()
        redis.Redis.from_url(REDIS_URL, socket_connect_timeout=2).ping()
    except (psycopg.OperationalError, redis.RedisError, OSError) as exc:
        print(
            f"bench_load: skipped, needs PostgreSQL at 127.0.0.1:5432 and Redis at 127.0.0.1:6379 ({exc})"
        )
        return 0
    configs = [
        ("one process (Redis)", 1, "redis", True),
        ("two processes, Redis", 2, "redis", True),
        ("two processes, database", 2, "database", True),
        ("two processes, nothing shared", 2, "off", True),
        ("one process (Redis), random pressers", 1, "redis", False),
    ]
    print(
        f"({ANNOTATORS} annotators thinking {THINK_S[0]:g}..{THINK_S[1]:g} s, {CANDIDATES} candidates, "
        f"256x256 demo world, {SECONDS:g} s per configuration, PostgreSQL; keypress = answer + next query)"
    )
    p95_one = None
    failed = False
    for name, processes, sharing, people in configs:
        tally, lost, setup_s, (before, after), cpu, hit_share = configuration(
            processes, sharing, people
        )
        ms = tally.keypress_ms
        p50, p95 = statistics.median(ms) if ms else float("nan"), percentile(ms, 95)
        if not people:
            assert p95_one is not None
            target = f"{p95 / p95_one:.2f}x the people's p95 on one process (for comparison)"
        elif processes == 1:
            p95_one = p95
            target = f"target p95 <= {TARGET_P95_MS:g} ms {verdict(p95, TARGET_P95_MS)}"
        elif sharing == "off":
            assert p95_one is not None
            target = f"{p95 / p95_one:.2f}x one process's p95 (for comparison: every belief not held is replayed)"
        elif sharing == "database":
            assert p95_one is not None
            target = f"{p95 / p95_one:.2f}x one process's p95 (for comparison: the fallback without Redis)"
        else:
            assert p95_one is not None
            ratio = p95 / p95_one
            target = f"{ratio:.2f}x one process's p95, target <= {TWO_OVER_ONE:g}x {verdict(ratio, TWO_OVER_ONE)}"
        print(
            f"keypress-to-next-pair, {name}: p50 {p50:.1f} ms, p95 {p95:.1f} ms over {len(ms)} keypresses; "
            f"answers lost {lost}, errors {len(tally.errors)}; {target}; "
            f"server CPU {1000.0 * cpu / max(len(ms), 1):.0f} ms per keypress "
            f"(sessions made in {setup_s:.1f} s; load average {before:.1f} -> {after:.1f} on {os.cpu_count()} cores)",
            flush=True,
        )
        print(f"  answers found worked out ahead in their process: {100.0 * hit_share:.0f}%")
        for e in tally.errors[:3]:
            print(f"  error: {e}")
        failed |= lost > 0 or bool(tally.errors)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
