"""The labelling service under load: 20 annotators at once on the 256 x 256 demo world.

A real ``stealthnav serve`` (uvicorn, SQLite in WAL mode, a temporary data dir)
serves 20 simulated annotators (httpx, async, one task each), each in a session
of its own with 15 candidates. An annotator loops: GET the query, look at it for
a while (a think time drawn from 1.5..4.5 s: a person compares two trajectories
on a map and in 3D before clicking), POST an answer (a, b, equal or skip at
random). Annotators open their page at different moments: each starts after a
delay drawn from the same range. Printed: p50
and p95 of GET .../query and POST .../answers over every annotator's requests
(target: p95 <= 150 ms for both), each with its ratio to GET /api/health polled
under the same load in the same run (the cost of the stack itself).
"""

from __future__ import annotations

import asyncio
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import httpx  # noqa: E402
import numpy as np  # noqa: E402
from common import verdict  # noqa: E402
from scipy.ndimage import distance_transform_edt  # noqa: E402

from backend.world.demo import demo_world  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ANNOTATORS = 20
CANDIDATES = 15
ANSWERS = 12
TARGET_MS = 150.0
THINK_S = (1.5, 4.5)
SEED = 0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def open_points() -> np.ndarray:
    """[x, y] of cells of the demo world at least 4 m from obstacles and water."""
    world = demo_world(seed=SEED, size=256)
    blocked = world.lethal_mask | (world.labels == world.classes.index("water"))
    rows, cols = np.nonzero(distance_transform_edt(~blocked) * world.resolution >= 4.0)
    return world.grid.cells_to_points(np.stack([rows, cols], axis=1))


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


async def annotator(
    client: httpx.AsyncClient, k: int, session: dict[str, object], times: dict[str, list[float]]
) -> None:
    rng = np.random.default_rng([SEED, k])
    sid, headers = session["id"], {"X-Session-Token": str(session["token"])}
    await asyncio.sleep(float(rng.uniform(*THINK_S)))
    for _ in range(ANSWERS):
        t0 = time.perf_counter()
        r = await client.get(f"/api/sessions/{sid}/query")
        times["query"].append((time.perf_counter() - t0) * 1000)
        if r.status_code == 409:  # every pair asked
            return
        r.raise_for_status()
        await asyncio.sleep(float(rng.uniform(*THINK_S)))
        choice = str(rng.choice(["a", "b", "equal", "skip"], p=[0.4, 0.4, 0.15, 0.05]))
        t0 = time.perf_counter()
        a = await client.post(
            f"/api/sessions/{sid}/answers",
            json={"query_id": r.json()["query_id"], "choice": choice},
            headers=headers,
        )
        times["answer"].append((time.perf_counter() - t0) * 1000)
        assert a.status_code == 201, a.text


async def health_poller(client: httpx.AsyncClient, stop: asyncio.Event, out: list[float]) -> None:
    while not stop.is_set():
        t0 = time.perf_counter()
        (await client.get("/api/health")).raise_for_status()
        out.append((time.perf_counter() - t0) * 1000)
        await asyncio.sleep(0.1)


async def run(url: str) -> dict[str, list[float]]:
    times: dict[str, list[float]] = {"query": [], "answer": [], "health": []}
    pts = open_points()
    rng = np.random.default_rng(SEED)
    limits = httpx.Limits(max_connections=ANNOTATORS + 5)
    async with httpx.AsyncClient(base_url=url, timeout=300, limits=limits) as client:
        scene = (await client.get("/api/scenes")).json()[0]["id"]
        sessions = []
        t0 = time.perf_counter()
        for k in range(ANNOTATORS):
            while True:
                start, goal = pts[rng.integers(len(pts), size=2)]
                if np.linalg.norm(goal - start) > 120:
                    break
            r = await client.post("/api/sessions", json={
                "scene_id": scene, "annotator": f"annotator-{k}", "mode": "traversability",
                "start": start.tolist(), "goal": goal.tolist(), "n_candidates": CANDIDATES, "seed": k,
            })  # fmt: skip
            r.raise_for_status()
            sessions.append(r.json())
        made = time.perf_counter() - t0
        print(f"(setup: {ANNOTATORS} sessions of {CANDIDATES} candidates made in {made:.1f} s)")
        stop = asyncio.Event()
        poller = asyncio.create_task(health_poller(client, stop, times["health"]))
        await asyncio.gather(*(annotator(client, k, s, times) for k, s in enumerate(sessions)))
        stop.set()
        await poller
    return times


def main() -> None:
    data = Path(tempfile.mkdtemp(prefix="bench-service-"))
    port = free_port()
    env = {**os.environ, "STEALTHNAV_ADMIN_TOKEN": "bench", "STEALTHNAV_DEMO_SEED": str(SEED),
           "STEALTHNAV_DEMO_SIZE": "256"}  # fmt: skip
    env.pop("DATABASE_URL", None)
    log = (data / "server.log").open("wb")
    server = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "serve", "--port", str(port), "--data-dir",
         str(data), "--viewer-port", str(free_port())],
        cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    url = f"http://127.0.0.1:{port}"
    load_before = os.getloadavg()[0]
    try:
        deadline = time.monotonic() + 180
        while True:
            if server.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"the server did not start; see {data / 'server.log'}")
            try:
                if httpx.get(f"{url}/api/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.2)
        times = asyncio.run(run(url))
    finally:
        server.terminate()
        server.wait(timeout=30)
        log.close()
    print(
        f"(machine load average, 1 min: {load_before:.1f} before, {os.getloadavg()[0]:.1f} after, "
        f"on {os.cpu_count()} cores)"
    )
    base = statistics.median(times["health"])
    base95 = percentile(times["health"], 95)
    print(
        f"GET /api/health under load (baseline): p50 {base:.1f} ms, p95 {base95:.1f} ms, "
        f"{len(times['health'])} requests"
    )
    for name, label in (("query", "GET .../query"), ("answer", "POST .../answers")):
        p50, p95 = percentile(times[name], 50), percentile(times[name], 95)
        print(
            f"{label}, {ANNOTATORS} annotators x {CANDIDATES} candidates, 256x256: "
            f"p50 {p50:.1f} ms, p95 {p95:.1f} ms over {len(times[name])} requests; "
            f"target p95 <= {TARGET_MS:g} ms {verdict(p95, TARGET_MS)}; "
            f"p95 {p95 / max(base95, 1e-9):.1f}x the health check's"
        )


if __name__ == "__main__":
    main()
