"""A busy study on the dashboard: are the pooled weights ready when it loads after an answer?

A real server (uvicorn in a thread, SQLite, the 64 x 64 demo world, one fit
worker process) holds a study of 8 annotators x 30 answers (15 candidates),
answered through the API. Then, for each delay in DELAYS, one more answer is
posted and, that long after it, GET /api/studies/{id}/weights is timed: the
fit the answer started in the background is ready, or nearly. Baseline in the
same run: the same GET once the fit is dropped from the cache (a cold fit, made
for the request, as every read after an answer was before); the delays are
multiples of a cold fit measured first, so that a slower machine waits longer.
Printed: each delay's read time and its ratio to the cold fit (targets in
DELAYS), and /api/health's p95 while a fit runs (target <= 150 ms, the
service's latency target; beside it, its ratio to the idle p95).
"""

from __future__ import annotations

import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import httpx  # noqa: E402
import numpy as np  # noqa: E402
import uvicorn  # noqa: E402
from common import verdict  # noqa: E402

from backend.app import create_app  # noqa: E402
from backend.config import Settings  # noqa: E402

ANNOTATORS = 8
ANSWERS = 30
DELAYS = {0.0: 1.2, 0.5: 1.0, 1.5: 0.1}
"""The time from an answer to the dashboard's read, in cold fits (measured first, in the same
run) -> the target ratio of the read to a cold fit: at once, no slower than a cold fit (the
answer's fit is taken, or a request's starts at once on the spare worker); half a fit on, the
rest of it; a fit and a half on, a cache read."""
HEALTH_MS = 150.0
TOKEN = "bench-admin"
ADMIN = {"Authorization": f"Bearer {TOKEN}"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def answer(api: httpx.Client, inv: dict[str, str], rng: np.random.Generator) -> None:
    sid = inv["session_id"]
    q = api.get(f"/api/sessions/{sid}/query").raise_for_status().json()
    api.post(f"/api/sessions/{sid}/answers", headers={"X-Session-Token": inv["token"]},
             json={"query_id": q["query_id"], "choice": str(rng.choice(["a", "b"]))},
             ).raise_for_status()  # fmt: skip


def health_p95(api: httpx.Client, n: int = 40) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        api.get("/api/health").raise_for_status()
        times.append(time.perf_counter() - t0)
        time.sleep(0.02)
    return float(np.percentile(times, 95))


def main() -> None:
    data = Path(tempfile.mkdtemp(prefix="bench-study-service-"))
    settings = Settings(data_dir=data, admin_token=TOKEN, demo_size=64, demo_seed=1,
                        log_requests=False, belief_workers=0, study_fit_workers=1)  # fmt: skip
    app = create_app(settings)
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_config=None))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    runtime = app.state.runtime
    rng = np.random.default_rng(0)
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=600) as api:
            scene = api.get("/api/scenes").json()[0]
            ox, oy, res = *scene["origin"], scene["resolution"]
            size = scene["width"] * res
            for fx, fy, gx, gy in (
                (0.1, 0.1, 0.9, 0.9),
                (0.1, 0.5, 0.9, 0.5),
                (0.5, 0.1, 0.5, 0.9),
            ):
                r = api.post("/api/studies", headers=ADMIN, json={
                    "name": "bench", "scene_id": scene["id"], "mode": "traversability",
                    "start": [ox + fx * size, oy + fy * size],
                    "goal": [ox + gx * size, oy + gy * size],
                    "n_candidates": 15, "target_answers": ANSWERS + len(DELAYS) + 2,
                    "repeats": 0})  # fmt: skip
                if r.status_code == 201:
                    break
            study = r.raise_for_status().json()
            base = f"/api/studies/{study['id']}"
            invs = api.post(f"{base}/invitations", headers=ADMIN, json={
                "annotators": [f"a{k}" for k in range(ANNOTATORS)]}).raise_for_status().json()  # fmt: skip
            for _ in range(ANSWERS):
                for inv in invs:
                    answer(api, inv, rng)
            idle = health_p95(api)
            while runtime.fits.state().running or runtime.fits.state().queued:
                time.sleep(0.05)
            runtime.studies.discard_where(lambda k: k[0] == "pooled")
            t0 = time.perf_counter()
            api.get(f"{base}/weights", headers=ADMIN).raise_for_status()
            fit_s = time.perf_counter() - t0
            print(
                f"a cold fit of {ANNOTATORS * ANSWERS} answers in a request: {fit_s * 1000:.0f} ms"
            )
            for k, (fits, limit) in enumerate(DELAYS.items()):
                answer(api, invs[0], rng)
                delay = fits * fit_s
                time.sleep(delay)
                t0 = time.perf_counter()
                api.get(f"{base}/weights", headers=ADMIN).raise_for_status()
                warm = time.perf_counter() - t0
                while runtime.fits.state().running or runtime.fits.state().queued:
                    time.sleep(0.05)
                runtime.studies.discard_where(lambda k: k[0] in ("pooled", "curve"))
                t0 = time.perf_counter()
                api.get(f"{base}/weights", headers=ADMIN).raise_for_status()
                cold = time.perf_counter() - t0
                n = ANNOTATORS * ANSWERS + 1 + k
                print(f"GET weights {fits} cold fits ({delay:.1f} s) after answer {n}: "
                      f"{warm * 1000:.0f} ms; a cold fit now {cold * 1000:.0f} ms; ratio "
                      f"{warm / cold:.3f} (target <= {limit}) {verdict(warm / cold, limit)}")  # fmt: skip
            # /api/health while a fit of every answer runs.
            runtime.studies.discard_where(lambda k: k[0] == "pooled")

            def read() -> None:
                with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=600) as own:
                    own.get(f"{base}/weights", headers=ADMIN).raise_for_status()

            reading = threading.Thread(target=read)
            reading.start()
            busy = health_p95(api, 20)
            reading.join()
            print(f"/api/health p95 during a fit {busy * 1000:.1f} ms (target <= {HEALTH_MS:.0f}) "
                  f"{verdict(busy * 1000, HEALTH_MS)}; idle {idle * 1000:.1f} ms, ratio "
                  f"{busy / idle:.2f}")  # fmt: skip
    finally:
        server.should_exit = True
        thread.join(timeout=60)


if __name__ == "__main__":
    main()
