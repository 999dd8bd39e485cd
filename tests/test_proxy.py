"""nginx with deploy/nginx.conf, the file docker-compose.yml mounts, in front of two real
``stealthnav serve`` processes (each with its own data dir) on one PostgreSQL and Redis.

nginx runs unprivileged from a directory of the test's own (pid, logs and temporary files
there, a free port on 127.0.0.1, in the foreground). Its main file only includes the
repository's deploy/nginx.conf, with the two per-deployment files beside it: compose's
deploy/nginx.d/upstream.conf with each service name replaced by a process's address here,
and a ``listen`` on the free port. Every rule, the proxy's failover among them, is the one
file compose uses.

The checks: the pages and the API pass, the metrics do not; a labelling session through the
proxy lands on both processes and has the weights of a replay of its answers; a request id
comes back and is logged by nginx and by the process that answered; an upload up to the
API's own limit reaches the API and a larger one gets the API's kind of 413; and with one
process killed mid-session the proxy's next requests succeed, an answer that process had
taken gets a clear 502, and sending it again stores it once.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import redis

from backend.api.main import UPLOAD_OVERHEAD_BYTES, BodySizeGuard
from backend.config import Settings
from backend.world.demo import demo_world
from backend.world.formats import npz_bytes
from tests.e2e.live_server import LiveServer, end_process, free_port, passable_mission
from tests.test_scale import (
    CHOICES,
    REDIS_URL,
    _answer,
    _redis_or_skip,
    _replayed,
    _same_weights,
    two_servers,
)

ROOT = Path(__file__).resolve().parents[1]
NGINX_CONF = ROOT / "deploy" / "nginx.conf"
UPSTREAM_CONF = ROOT / "deploy" / "nginx.d" / "upstream.conf"
ANSWERS_ROUTE = "/api/sessions/{session_id}/answers"


def nginx_binary() -> str | None:
    """Debian's nginx (``make install-test`` installs it), on the PATH or in /usr/sbin."""
    found = shutil.which("nginx")
    if found:
        return found
    return "/usr/sbin/nginx" if os.access("/usr/sbin/nginx", os.X_OK) else None


def _size_bytes(value: str) -> int:
    """An nginx size (``129m``, ``512k``, ``1g`` or bytes) in bytes."""
    match = re.fullmatch(r"(\d+)([kmg]?)", value.strip().lower())
    assert match, f"not an nginx size: {value!r}"
    return int(match[1]) * {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30}[match[2]]


def _directive(name: str) -> str:
    """The one value of directive ``name`` in deploy/nginx.conf."""
    found = re.findall(rf"^\s*{name}\s+([^;]+);", NGINX_CONF.read_text(), re.M)
    assert len(found) == 1, f"{name}: {found}"
    return str(found[0])


class Nginx:
    """nginx over deploy/nginx.conf in ``root``, sending requests to ``upstreams``
    (host:port each, in the order of compose's upstream.conf), on a free port of 127.0.0.1."""

    def __init__(self, binary: str, root: Path, upstreams: list[str]) -> None:
        self.binary = binary
        self.root = root
        self.upstreams = upstreams
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.access_log = root / "access.log"
        self.error_log = root / "error.log"
        self.process: subprocess.Popen[bytes] | None = None

    def _write_config(self) -> Path:
        site = self.root / "stealthnav"
        site.mkdir(parents=True)
        compose = UPSTREAM_CONF.read_text()
        names = re.findall(r"^\s*server\s+(\S+)", compose, re.M)
        assert len(names) == len(self.upstreams), (names, self.upstreams)
        for name, address in zip(names, self.upstreams, strict=True):
            compose = re.sub(rf"^(\s*server\s+){re.escape(name)}(?=\s)", rf"\g<1>{address}",
                             compose, flags=re.M)  # fmt: skip
        (site / "upstream.conf").write_text(compose)
        (site / "listen.conf").write_text(f"listen 127.0.0.1:{self.port};\n")
        temp = self.root / "temp"
        for kind in ("body", "proxy", "fastcgi", "uwsgi", "scgi"):
            (temp / kind).mkdir(parents=True)
        # Started by root, nginx's workers would become "nobody", who cannot read this directory.
        user = "user root;" if os.geteuid() == 0 else ""
        main = self.root / "nginx.conf"
        main.write_text(f"""
{user}
worker_processes 1;
pid {self.root}/nginx.pid;
error_log {self.error_log} info;
events {{ worker_connections 256; }}
http {{
    client_body_temp_path {temp}/body;
    proxy_temp_path {temp}/proxy;
    fastcgi_temp_path {temp}/fastcgi;
    uwsgi_temp_path {temp}/uwsgi;
    scgi_temp_path {temp}/scgi;
    include {NGINX_CONF};
}}
""")
        return main

    def start(self) -> Nginx:
        main = self._write_config()
        base = [self.binary, "-p", str(self.root), "-e", str(self.error_log), "-c", str(main)]
        checked = subprocess.run([*base, "-t"], capture_output=True, text=True, timeout=30)
        assert checked.returncode == 0, f"nginx -t refuses the configuration:\n{checked.stderr}"
        self._log = self.access_log.open("wb")  # access_log /dev/stdout
        self.process = subprocess.Popen(
            [*base, "-g", "daemon off;"], stdout=self._log, stderr=subprocess.STDOUT
        )
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            assert self.process.poll() is None, self.error_log.read_text(errors="replace")
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=1):
                    return self
            except OSError:
                time.sleep(0.05)
        self.stop()
        raise RuntimeError(f"nginx did not listen within 30 s:\n{self.error_log.read_text()}")

    def stop(self) -> None:
        end_process(self.process, signal.SIGQUIT)  # graceful: finish what is in flight
        self.process = None
        if getattr(self, "_log", None) is not None:
            self._log.close()
            self._log = None

    def lines(self, at_least: int = 0) -> list[dict[str, Any]]:
        """nginx's JSON access lines so far, once there are ``at_least`` (nginx writes a
        request's line just after its response)."""
        deadline = time.monotonic() + 10
        while True:
            text = self.access_log.read_text(errors="replace")
            lines = [json.loads(ln) for ln in text.splitlines() if ln.startswith("{")]
            if len(lines) >= at_least or time.monotonic() > deadline:
                return lines
            time.sleep(0.02)

    def client(self, admin_token: str) -> httpx.Client:
        return httpx.Client(
            base_url=self.url, timeout=120.0, headers={"Authorization": f"Bearer {admin_token}"}
        )

    def __enter__(self) -> Nginx:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


@dataclass
class Deployment:
    one: LiveServer
    two: LiveServer
    proxy: Nginx
    api: httpx.Client
    """A client of the API through the proxy, with the admin token."""


@contextmanager
def deployment(root: Path, database: str) -> Iterator[Deployment]:
    """Two servers sharing chain states through Redis (a key prefix of our own), behind nginx."""
    binary = nginx_binary()
    if binary is None:
        pytest.skip("No nginx binary (make install-test installs Debian's nginx-light)")
    _redis_or_skip()
    prefix = f"test-{uuid.uuid4().hex[:12]}:"
    env = {"REDIS_URL": REDIS_URL, "STEALTHNAV_REDIS_PREFIX": prefix,
           "STEALTHNAV_LOG_FORMAT": "json"}  # fmt: skip
    try:
        with ExitStack() as stack:
            one, two = stack.enter_context(two_servers(root, database, env))
            hosts = [s.url.removeprefix("http://") for s in (one, two)]
            proxy = stack.enter_context(Nginx(binary, root / "nginx", hosts))
            api = stack.enter_context(proxy.client(one.admin_token))
            yield Deployment(one, two, proxy, api)
    finally:
        client = redis.Redis.from_url(REDIS_URL)
        for key in client.scan_iter(f"{prefix}*"):
            client.delete(key)
        client.close()


@pytest.fixture(scope="module")
def deployed(
    tmp_path_factory: pytest.TempPathFactory, postgres_schema_factory: Callable[[], str]
) -> Iterator[Deployment]:
    with deployment(tmp_path_factory.mktemp("proxy"), postgres_schema_factory()) as d:
        yield d


def _requests(server: LiveServer, method: str, route: str, status: str | None = None) -> float:
    """How many ``method route`` requests ``server`` answered (with ``status``), by its metrics."""
    text = httpx.get(f"{server.url}/api/metrics", timeout=10).text
    total = 0.0
    pattern = re.compile(r"^stealthnav_http_requests_total\{(.*)\} (\S+)$", re.M)
    for labels, value in pattern.findall(text):
        got = dict(re.findall(r'(\w+)="([^"]*)"', labels))
        if got["method"] == method and got["route"] == route:
            if status is None or got["status"] == status:
                total += float(value)
    return total


def _waiting_at(port: int) -> int:
    """What waits, unread, at a local TCP port: connections not yet accepted by its listening
    socket plus bytes not yet read by its accepted ones (Linux's /proc/net/tcp)."""
    total = 0
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            local, queues = row.split()[1], row.split()[4]
            if int(local.rsplit(":", 1)[1], 16) == port:
                total += int(queues.split(":")[1], 16)
    return total


def _logged_ids(server: LiveServer) -> set[str]:
    """The request ids on the JSON lines of ``server``'s log."""
    ids = set()
    for line in server.log_path.read_text(errors="replace").splitlines():
        if line.startswith("{"):
            rid = json.loads(line).get("request_id")
            if rid:
                ids.add(rid)
    return ids


def _new_session(api: httpx.Client, annotator: str, seed: int) -> dict[str, Any]:
    scene = api.get("/api/scenes").json()[0]
    mission = passable_mission(api, scene)
    r = api.post("/api/sessions", json={
        "scene_id": scene["id"], "annotator": annotator, "mode": "traversability",
        "start": mission["start"], "goal": mission["goal"], "n_candidates": 8, "seed": seed,
    })  # fmt: skip
    assert r.status_code == 201, r.text
    return dict(r.json())


# ---------------------------------------------------------------------- the files agree
def test_the_proxys_body_limit_and_refusal_are_the_apis() -> None:
    """nginx lets through exactly the bodies the API reads, and refuses a larger one with the
    sentence the API itself would give."""
    api_limit = Settings.model_fields["max_upload_bytes"].default + UPLOAD_OVERHEAD_BYTES
    assert _size_bytes(_directive("client_max_body_size")) == api_limit
    refusal = json.loads(BodySizeGuard(None, api_limit)._refusal().body)
    conf = NGINX_CONF.read_text()
    (body,) = re.findall(r"return 413 '([^']*)'", conf)
    assert json.loads(body.replace("\\n", "\n")) == refusal  # nginx's \n, a new line
    # Each of nginx's own answers is the API's kind: JSON with a sentence in "detail".
    answers = re.findall(r"return (\d{3}) '([^']*)'", conf)
    assert {code for code, _ in answers} == {"413", "502", "504"}
    assert all(json.loads(text.replace("\\n", "\n"))["detail"] for _, text in answers)


# ---------------------------------------------------------------------- nginx for real
@pytest.mark.slow
@pytest.mark.postgres
@pytest.mark.xdist_group("proxy")
def test_the_pages_and_the_api_pass_the_proxy_and_the_metrics_do_not(
    deployed: Deployment,
) -> None:
    d = deployed
    seen = len(d.proxy.lines())
    label = d.api.get("/label")
    assert label.status_code == 200
    assert label.content == (ROOT / "frontend" / "label.html").read_bytes()
    health = d.api.get("/api/health")
    assert health.status_code == 200 and health.json()["status"] == "ok"
    assert d.api.get("/api/metrics").status_code == 404  # each process is scraped on its own
    assert "stealthnav_http_requests_total" in httpx.get(f"{d.one.url}/api/metrics").text
    lines = d.proxy.lines(seen + 3)[seen:]
    assert [(ln["path"], ln["status"]) for ln in lines] == [
        ("/label", 200), ("/api/health", 200), ("/api/metrics", 404)
    ]  # fmt: skip
    served = {ln["upstream"] for ln in lines[:2]}
    assert served == {s.url.removeprefix("http://") for s in (d.one, d.two)}  # round-robin


@pytest.mark.slow
@pytest.mark.postgres
@pytest.mark.xdist_group("proxy")
def test_a_session_through_the_proxy_lands_on_both_processes_with_the_weights_of_a_replay(
    deployed: Deployment,
) -> None:
    d = deployed
    before = [_requests(s, "POST", ANSWERS_ROUTE, "201") for s in (d.one, d.two)]
    s = _new_session(d.api, "through the proxy", seed=4)
    for choice in CHOICES:  # three requests an answer: round-robin puts answers on both
        q = d.api.get(f"/api/sessions/{s['id']}/query")
        assert q.status_code == 200, q.text
        reply = _answer(d.api, s, q.json()["query_id"], choice)
        assert reply.status_code == 201, reply.text
        assert d.api.get(f"/api/sessions/{s['id']}/weights").status_code == 200
    taken = [
        _requests(x, "POST", ANSWERS_ROUTE, "201") - b
        for x, b in zip((d.one, d.two), before, strict=True)
    ]
    assert sum(taken) == len(CHOICES) and min(taken) >= 1, taken
    weights = []
    for server in (d.one, d.two):
        with server.client() as direct:
            weights.append(direct.get(f"/api/sessions/{s['id']}/weights").json())
    through = d.api.get(f"/api/sessions/{s['id']}/weights").json()
    assert weights[0] == weights[1] == through
    export = d.api.get(f"/api/sessions/{s['id']}/export").json()
    assert [a["choice"] for a in export["answers"]] == CHOICES
    assert _same_weights(through, _replayed(export))
    # nginx's own access lines say the same: the session's requests went to both.
    upstreams = {ln["upstream"] for ln in d.proxy.lines() if s["id"] in ln["path"]}
    assert upstreams == {x.url.removeprefix("http://") for x in (d.one, d.two)}


@pytest.mark.slow
@pytest.mark.postgres
@pytest.mark.xdist_group("proxy")
def test_a_request_id_comes_back_and_is_logged_by_nginx_and_by_the_process(
    deployed: Deployment,
) -> None:
    d = deployed
    seen = len(d.proxy.lines())
    given = f"client-{uuid.uuid4().hex[:8]}"
    sent = d.api.get("/api/health", headers={"X-Request-ID": given})
    made = d.api.get("/api/health")  # no id: nginx makes one
    refused = d.api.get("/api/health", headers={"X-Request-ID": "two words"})  # not an id
    assert sent.headers["x-request-id"] == given
    assert re.fullmatch(r"[0-9a-f]{32}", made.headers["x-request-id"])
    assert refused.headers["x-request-id"] != "two words"
    ids = [r.headers["x-request-id"] for r in (sent, made, refused)]
    in_nginx = [ln["request_id"] for ln in d.proxy.lines(seen + 3)[seen:]]
    assert in_nginx == ids  # one id per request, the same in the response and both logs
    deadline = time.monotonic() + 10  # a process logs a request just after its response
    while not set(ids) <= (logged := _logged_ids(d.one) | _logged_ids(d.two)):
        assert time.monotonic() < deadline, set(ids) - logged
        time.sleep(0.05)


@pytest.mark.slow
@pytest.mark.postgres
@pytest.mark.xdist_group("proxy")
def test_an_upload_up_to_the_apis_limit_reaches_it_and_a_larger_one_gets_a_clear_413(
    deployed: Deployment, tmp_path: Path
) -> None:
    d = deployed
    # A real scene of over 1 MiB (nginx's default limit), uncompressed.
    with np.load(io.BytesIO(npz_bytes(demo_world(seed=3, size=384)))) as z:
        buf = io.BytesIO()
        np.savez(buf, **{k: z[k] for k in z.files})
    scene_file = buf.getvalue()
    assert len(scene_file) > 1 << 20
    up = d.api.post("/api/scenes/upload", files={"file": ("big.npz", scene_file)},
                    data={"name": "through the proxy"})  # fmt: skip
    assert up.status_code == 201, up.text
    with d.two.client() as direct:
        assert direct.get(f"/api/scenes/{up.json()['id']}").json() == up.json()

    # A file of the API's largest size passes nginx: the API reads it (and finds no scene in it).
    largest = tmp_path / "largest.npz"
    with largest.open("wb") as f:
        f.truncate(Settings.model_fields["max_upload_bytes"].default)
    with largest.open("rb") as f:
        r = d.api.post("/api/scenes/upload", files={"file": ("largest.npz", f)},
                       data={"name": "largest"})  # fmt: skip
    assert r.status_code == 400, r.text[:300]
    assert r.json()["detail"] and "larger than" not in r.json()["detail"]

    # A body one byte over what the API reads is refused by nginx before any of it is sent,
    # with the API's own sentence and a request id.
    limit = _size_bytes(_directive("client_max_body_size"))
    with socket.create_connection(("127.0.0.1", d.proxy.port), timeout=30) as sock:
        sock.sendall(
            f"POST /api/scenes/upload HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            f"Content-Type: application/octet-stream\r\nContent-Length: {limit + 1}\r\n\r\n".encode()
        )
        reply = b""
        while b"\r\n\r\n" not in reply or not reply.rstrip().endswith(b"}"):
            chunk = sock.recv(65536)
            if not chunk:
                break
            reply += chunk
    head, _, body = reply.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 413"), head
    assert b"application/json" in head.lower() and b"x-request-id" in head.lower()
    assert "crop or downsample" in json.loads(body)["detail"]


@pytest.mark.slow
@pytest.mark.postgres
def test_with_a_process_killed_mid_session_the_proxy_goes_on_and_no_answer_is_lost_or_doubled(
    tmp_path: Path, postgres_schema_factory: Callable[[], str]
) -> None:
    with deployment(tmp_path, postgres_schema_factory()) as d:
        s = _new_session(d.api, "killed behind the proxy", seed=6)
        acknowledged = []
        for choice in CHOICES[:3]:
            q = d.api.get(f"/api/sessions/{s['id']}/query").json()
            reply = _answer(d.api, s, q["query_id"], choice)
            assert reply.status_code == 201, reply.text
            acknowledged.append(reply.json()["answer_id"])
        one = d.one.url.removeprefix("http://")
        two = d.two.url.removeprefix("http://")

        # Round-robin: after a request to the second process, the next goes to the first.
        q = d.api.get(f"/api/sessions/{s['id']}/query").json()
        for _ in range(2):
            seen = len(d.proxy.lines())
            d.api.get("/api/health")
            if d.proxy.lines(seen + 1)[-1]["upstream"] == two:
                break
        assert d.proxy.lines()[-1]["upstream"] == two

        # The first process stops (SIGSTOP) with an answer and a GET sent to it, then is killed.
        assert d.one.process is not None
        d.one.process.send_signal(signal.SIGSTOP)
        results: dict[str, httpx.Response] = {}

        def send(name: str, call: Callable[[], httpx.Response]) -> threading.Thread:
            thread = threading.Thread(target=lambda: results.__setitem__(name, call()))
            thread.start()
            return thread

        def until(arrived: Callable[[], bool]) -> None:
            deadline = time.monotonic() + 30
            while not arrived():
                assert time.monotonic() < deadline, "nginx did not pass the request on"
                time.sleep(0.01)

        port = d.one.port
        with d.proxy.client(d.one.admin_token) as other:  # connections of their own
            waiting = _waiting_at(port)  # one at a time, so that round-robin says where each goes
            threads = [send("answer", lambda: _answer(d.api, s, q["query_id"], "b"))]  # first
            until(lambda: _waiting_at(port) > waiting)
            threads.append(
                send("to the second", lambda: other.get(f"/api/sessions/{s['id']}/weights"))
            )
            until(lambda: "to the second" in results)
            waiting = _waiting_at(port)
            threads.append(send("query", lambda: other.get(f"/api/sessions/{s['id']}/query")))
            until(lambda: _waiting_at(port) > waiting)  # to the first
            d.one.process.kill()  # SIGKILL: no shutdown, no flush
            d.one.process.wait(timeout=10)
            for thread in threads:
                thread.join(timeout=60)

        # The answer had reached the first process: nginx does not resend a POST; the client
        # is told to send it again, in the API's JSON.
        lost = results["answer"]
        assert lost.status_code == 502, lost.text
        assert "send it again" in lost.json()["detail"] and lost.headers["x-request-id"]
        # The GET sent to the first process went on to the second.
        assert results["to the second"].status_code == 200
        assert results["query"].status_code == 200
        assert results["query"].json()["query_id"] == q["query_id"]
        retried = [ln for ln in d.proxy.lines(seen + 4) if ln["upstream"] == f"{one}, {two}"]
        assert any(ln["method"] == "GET" and ln["status"] == 200 for ln in retried), retried

        # Sent again: stored once (201), and again: the same answer (200), not a second one.
        again = _answer(d.api, s, q["query_id"], "b")
        assert again.status_code == 201, again.text
        acknowledged.append(again.json()["answer_id"])
        twice = _answer(d.api, s, q["query_id"], "b")
        assert twice.status_code == 200 and twice.json()["answer_id"] == again.json()["answer_id"]

        # The proxy's next requests all succeed, on the second process.
        after = len(d.proxy.lines(seen + 6))  # the probe, the three in flight, the two above
        for choice in CHOICES[4:]:
            q = d.api.get(f"/api/sessions/{s['id']}/query")
            assert q.status_code == 200, q.text
            reply = _answer(d.api, s, q.json()["query_id"], choice)
            assert reply.status_code == 201, reply.text
            acknowledged.append(reply.json()["answer_id"])
            assert d.api.get(f"/api/sessions/{s['id']}/weights").status_code == 200
        later = d.proxy.lines(after + 3 * len(CHOICES[4:]))[after:]
        assert len(later) == 3 * len(CHOICES[4:]) and all(ln["status"] < 500 for ln in later)

        export = d.api.get(f"/api/sessions/{s['id']}/export").json()
        stored = [a["answer_id"] for a in export["answers"]]
        assert stored == acknowledged  # every acknowledged answer, each once
        assert len({a["query_id"] for a in export["answers"]}) == len(stored)
        assert _same_weights(
            d.api.get(f"/api/sessions/{s['id']}/weights").json(), _replayed(export)
        )
