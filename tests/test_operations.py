"""Operating a deployment: dump and restore, a backup while serving, request ids, metrics.

The data is made by the real app (a demo scene, a labelled session, a costmap);
the archives are the commands' own (``stealthnav dump`` / ``restore`` / ``backup``).
"""

from __future__ import annotations

import io
import json
import logging
import re
import sqlite3
import subprocess
import sys
import tarfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi import APIRouter
from fastapi.testclient import TestClient

from backend.api.logs import JsonLogFormatter
from backend.app import create_app
from backend.cli import main
from backend.config import Settings
from backend.services import metrics
from backend.services.beliefs import BeliefPool, BeliefStep, Selection
from backend.store import make_engine, upgrade_database
from backend.store.archive import reflect, table_rows

MISSION = {"start": [4.5, 4.5], "goal": [59.5, 59.5]}


def _settings(data_dir: Path, database_url: str | None = None, **changes: Any) -> Settings:
    values: dict[str, Any] = {
        "data_dir": data_dir, "database_url": database_url, "admin_token": "ops-admin",
        "demo_seed": 1, "demo_size": 64, "belief_workers": 0, "log_requests": False,
    }  # fmt: skip
    values.update(changes)
    return Settings(**values)


def _populate(settings: Settings) -> dict[str, Any]:
    """A demo scene, a session with three answers and a costmap of its weights; what was seen."""
    with TestClient(create_app(settings)) as c:
        scene = c.get("/api/scenes").json()[0]
        s = c.post("/api/sessions", json={
            "scene_id": scene["id"], "annotator": "ops", "mode": "traversability",
            **MISSION, "n_candidates": 5, "seed": 2,
        }).json()  # fmt: skip
        for choice in ("a", "b", "equal"):
            q = c.get(f"/api/sessions/{s['id']}/query").json()
            r = c.post(f"/api/sessions/{s['id']}/answers",
                       json={"query_id": q["query_id"], "choice": choice},
                       headers={"X-Session-Token": s["token"]})  # fmt: skip
            assert r.status_code == 201, r.text
        r = c.post("/api/costmaps", json={
            "scene_id": scene["id"], "traversability": {"session_id": s["id"]},
        })  # fmt: skip
        assert r.status_code == 201, r.text
        return {"session": s, "weights": c.get(f"/api/sessions/{s['id']}/weights").json()}


def _tables(url: str) -> dict[str, list[tuple[Any, ...]]]:
    engine = make_engine(url)
    try:
        return {name: table_rows(engine, t) for name, t in reflect(engine).tables.items()}
    finally:
        engine.dispose()


def _files(data_dir: Path) -> dict[str, bytes]:
    files = (p for p in sorted(data_dir.rglob("*")) if p.is_file())
    return {
        p.relative_to(data_dir).as_posix(): p.read_bytes()
        for p in files
        if not p.name.startswith("stealthnav.db") and p.relative_to(data_dir).parts[0] != "tmp"
    }


@pytest.fixture
def no_database_url(monkeypatch: pytest.MonkeyPatch) -> None:
    for key in ("DATABASE_URL", "STEALTHNAV_DATABASE_URL", "STEALTHNAV_DATA_DIR"):
        monkeypatch.delenv(key, raising=False)


# ---------------------------------------------------------------------- dump / restore
@pytest.mark.slow
def test_dump_and_restore_give_back_every_table_and_file_on_sqlite(
    tmp_path: Path, no_database_url: None, capsys: pytest.CaptureFixture[str]
) -> None:
    first, second = tmp_path / "first", tmp_path / "second"
    seen = _populate(_settings(first))
    archive = tmp_path / "dump.tar.gz"
    assert main(["dump", "--out", str(archive), "--data-dir", str(first)]) == 0
    assert re.search(r"wrote .*: \d+ rows in \d+ tables, \d+ files", capsys.readouterr().out)
    assert main(["restore", str(archive), "--data-dir", str(second)]) == 0

    before = _tables(_settings(first).resolved_database_url)
    after = _tables(_settings(second).resolved_database_url)
    assert set(after) == set(before) and len(before) >= 10
    assert after == before
    assert before["answers"] and before["costmaps"] and before["scenes"]
    assert _files(second) == _files(first)
    assert any(n.startswith("cache/") for n in _files(first))  # caches made while serving

    # The restored state serves: the same weights from a new process's view of it.
    with TestClient(create_app(_settings(second))) as c:
        assert len(c.get("/api/scenes").json()) == 1  # no second demo scene
        sid = seen["session"]["id"]
        assert c.get(f"/api/sessions/{sid}/weights").json() == seen["weights"]

    # Restoring over data needs --replace, and then gives the same state again.
    assert main(["restore", str(archive), "--data-dir", str(second)]) == 2
    assert "already holds data" in capsys.readouterr().err
    assert main(["restore", str(archive), "--data-dir", str(second), "--replace"]) == 0
    assert _tables(_settings(second).resolved_database_url) == before


@pytest.mark.slow
@pytest.mark.postgres
def test_dump_and_restore_round_trip_on_postgresql(
    tmp_path: Path,
    postgres_schema_factory: Callable[[], str],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    source, target = postgres_schema_factory(), postgres_schema_factory()
    _populate(_settings(tmp_path / "first", source))
    archive = tmp_path / "dump.tar.gz"
    monkeypatch.setenv("DATABASE_URL", source)
    assert main(["dump", "--out", str(archive), "--data-dir", str(tmp_path / "first")]) == 0
    monkeypatch.setenv("DATABASE_URL", target)
    assert main(["restore", str(archive), "--data-dir", str(tmp_path / "second")]) == 0, (
        capsys.readouterr().err
    )
    before, after = _tables(source), _tables(target)
    assert before["answers"] and after == before
    assert _files(tmp_path / "second") == _files(tmp_path / "first")


def _member_replaced(archive: Path, out: Path, name: str, data: bytes) -> None:
    """A copy of ``archive`` with member ``name`` holding ``data`` (the manifest untouched)."""
    with tarfile.open(archive, "r:gz") as src, tarfile.open(out, "w:gz") as dst:
        for info in src:
            f = src.extractfile(info)
            content = data if info.name == name else (f.read() if f else b"")
            info.size = len(content)
            dst.addfile(info, io.BytesIO(content))


def test_a_damaged_or_foreign_archive_is_refused_with_a_sentence(
    tmp_path: Path, no_database_url: None, capsys: pytest.CaptureFixture[str]
) -> None:
    data = tmp_path / "data"
    (data / "scenes").mkdir(parents=True)
    upgrade_database(_settings(data).resolved_database_url)
    (data / "scenes" / "one.npz").write_bytes(b"arrays")
    archive = tmp_path / "dump.tar.gz"
    assert main(["dump", "--out", str(archive), "--data-dir", str(data)]) == 0
    capsys.readouterr()
    target = tmp_path / "target"

    def refused(path: Path) -> str:
        assert main(["restore", str(path), "--data-dir", str(target)]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err
        return err

    damaged = tmp_path / "damaged.tar.gz"
    _member_replaced(archive, damaged, "files/scenes/one.npz", b"arrayz")
    assert "is damaged: files/scenes/one.npz does not match the checksum" in refused(damaged)

    truncated = tmp_path / "truncated.tar.gz"
    truncated.write_bytes(archive.read_bytes()[: archive.stat().st_size // 2])
    assert "is not a readable Stealthnav dump" in refused(truncated)

    foreign = tmp_path / "foreign.tar.gz"
    with tarfile.open(foreign, "w:gz") as tar:
        info = tarfile.TarInfo("notes.txt")
        info.size = 2
        tar.addfile(info, io.BytesIO(b"hi"))
    assert "is not a Stealthnav dump: it has no manifest.json" in refused(foreign)

    text = tmp_path / "notes.txt"
    text.write_text("not an archive")
    assert "is not a readable Stealthnav dump" in refused(text)
    assert "does not exist" in refused(tmp_path / "missing.tar.gz")
    assert main(["dump", "--out", str(data / "dump.tar.gz"), "--data-dir", str(data)]) == 2
    assert "inside the data dir" in capsys.readouterr().err
    assert not (target / "scenes" / "one.npz").exists()  # nothing was written


# ---------------------------------------------------------------------- backup while serving
WRITER = """
import sqlite3, sys, time
db = sqlite3.connect(sys.argv[1], timeout=30)
db.execute("PRAGMA journal_mode=WAL")
db.execute("CREATE TABLE IF NOT EXISTS probe (n INTEGER PRIMARY KEY, pad TEXT)")
db.commit()
print("ready", flush=True)
end = time.monotonic() + float(sys.argv[2])
n = 0
while time.monotonic() < end:
    n += 1
    db.execute("INSERT INTO probe VALUES (?, ?)", (n, "x" * 2000))
    db.commit()
print(n, flush=True)
"""


@pytest.mark.slow
def test_a_backup_taken_while_another_process_writes_is_whole(
    tmp_path: Path, no_database_url: None, capsys: pytest.CaptureFixture[str]
) -> None:
    data = tmp_path / "data"
    data.mkdir()
    url = _settings(data).resolved_database_url
    upgrade_database(url)
    writer = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(data / "stealthnav.db"), "3"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert writer.stdout is not None
    assert writer.stdout.readline().strip() == "ready"
    copies = []
    try:
        for k in range(3):
            time.sleep(0.3)
            out = tmp_path / f"copy{k}.db"
            assert main(["backup", "--out", str(out), "--data-dir", str(data)]) == 0
            assert "integrity ok" in capsys.readouterr().out
            copies.append(out)
    finally:
        written = int(writer.communicate(timeout=30)[0].strip())
    assert writer.returncode == 0  # the writer was never refused
    counts = []
    for copy in copies:
        with sqlite3.connect(copy) as db:
            assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
            n, top = db.execute("SELECT COUNT(*), MAX(n) FROM probe").fetchone()
            assert n == top  # every row up to the snapshot, none missing in between
            assert db.execute("SELECT version_num FROM alembic_version").fetchone()
            counts.append(n)
    assert 0 < counts[0] <= counts[1] <= counts[2] < written  # snapshots taken mid-way


def test_backup_of_a_postgresql_database_says_what_to_use(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("DATABASE_URL", "postgresql+psycopg://nobody@127.0.0.1:1/none")
    assert main(["backup", "--out", str(tmp_path / "x.db"), "--data-dir", str(tmp_path)]) == 2
    assert "use 'stealthnav dump'" in capsys.readouterr().err


# ---------------------------------------------------------------------- request ids, metrics
@pytest.fixture
def app_client(tmp_path: Path) -> Iterator[TestClient]:
    app = create_app(_settings(tmp_path / "data", log_requests=True))
    probe = APIRouter()
    work_log = logging.getLogger("stealthnav.services.probe")

    @probe.get("/api/probe")
    def work() -> dict[str, str]:  # a sync endpoint: it runs in a worker thread
        work_log.warning("working on it")
        return {"ok": "yes"}

    app.include_router(probe)
    with TestClient(app) as c:
        yield c


class _Lines(logging.Handler):
    def __init__(self) -> None:
        super().__init__()
        self.setFormatter(JsonLogFormatter())
        self.lines: list[dict[str, Any]] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(json.loads(self.format(record)))


def test_every_response_and_every_log_line_of_a_request_carry_its_id(
    app_client: TestClient,
) -> None:
    handler = _Lines()
    root = logging.getLogger()
    root.addHandler(handler)
    level = root.level
    root.setLevel(logging.INFO)
    try:
        given = app_client.get("/api/probe", headers={"X-Request-ID": "proxy-7f3a"})
        made = app_client.get("/api/probe")
        odd = app_client.get("/api/probe", headers={"X-Request-ID": "two words"})
        missing = app_client.get("/api/scenes/nope")
    finally:
        root.removeHandler(handler)
        root.setLevel(level)
    assert given.headers["x-request-id"] == "proxy-7f3a"
    assert re.fullmatch(r"[0-9a-f]{32}", made.headers["x-request-id"])
    assert re.fullmatch(r"[0-9a-f]{32}", odd.headers["x-request-id"])  # not taken as given
    assert missing.status_code == 404 and missing.headers["x-request-id"]
    for r in (given, made, odd, missing):
        mine = [ln for ln in handler.lines if ln.get("request_id") == r.headers["x-request-id"]]
        access = [ln for ln in mine if ln["logger"] == "stealthnav.access"]
        assert len(access) == 1 and access[0]["status"] == r.status_code
        if r is not missing:
            assert [ln["message"] for ln in mine if ln["logger"].endswith("probe")] == [
                "working on it"
            ]
    assert {ln["route"] for ln in handler.lines if "route" in ln} == {
        "/api/probe", "/api/scenes/{scene_id}"
    }  # fmt: skip


SAMPLE = re.compile(
    r'[a-zA-Z_:][a-zA-Z0-9_:]*(\{([a-zA-Z_][a-zA-Z0-9_]*="([^"\\]|\\.)*",?)*\})? '
    r"(-?[0-9.e+-]+|\+Inf|-Inf|NaN)"
)


def _scrape(client: TestClient) -> dict[str, float]:
    r = client.get("/api/metrics")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/plain; version=0.0.4")
    samples = {}
    typed = set()
    for line in r.text.splitlines():
        if line.startswith("# TYPE "):
            typed.add(line.split()[2])
        elif line.startswith("# HELP "):
            continue
        else:
            assert SAMPLE.fullmatch(line), f"not a Prometheus sample line: {line!r}"
            name, value = line.rsplit(" ", 1)
            samples[name] = float(value)
    families = {re.sub(r"(_bucket|_sum|_count)?(\{.*)?$", "", n) for n in samples}
    assert families <= typed  # every sample belongs to a declared family
    return samples


def test_metrics_parse_and_count_requests_and_belief_steps(app_client: TestClient) -> None:
    health = 'stealthnav_http_requests_total{method="GET",route="/api/health",status="200"}'
    latency = 'stealthnav_http_request_duration_seconds_count{method="GET",route="/api/health"}'
    before = _scrape(app_client)
    app_client.get("/api/health")
    app_client.get("/api/health")
    scene = app_client.get("/api/scenes").json()[0]
    s = app_client.post("/api/sessions", json={
        "scene_id": scene["id"], "annotator": "m", "mode": "traversability", **MISSION,
        "n_candidates": 5, "seed": 2,
    }).json()  # fmt: skip
    q = app_client.get(f"/api/sessions/{s['id']}/query").json()
    app_client.post(f"/api/sessions/{s['id']}/answers",
                    json={"query_id": q["query_id"], "choice": "a"},
                    headers={"X-Session-Token": s["token"]})  # fmt: skip
    after = _scrape(app_client)
    assert after[health] - before.get(health, 0) == 2
    assert after[latency] - before.get(latency, 0) == 2
    answers = 'stealthnav_http_requests_total{method="POST",route="/api/sessions/{session_id}/answers",status="201"}'
    assert after[answers] - before.get(answers, 0) == 1
    steps = "stealthnav_belief_steps_total"
    assert after[steps] - before[steps] >= 2  # the session's first pair, and the answer
    assert after["stealthnav_belief_queue_depth"] == 0  # no workers here
    # Speculation is counted where steps are asked (a test of its own); it is served here.
    for name in ("stealthnav_speculation_hits_total", "stealthnav_speculation_misses_total",
                 "stealthnav_speculative_steps_total", "stealthnav_study_fit_queue_depth"):  # fmt: skip
        assert name in after, name
    inf = 'stealthnav_http_request_duration_seconds_bucket{method="GET",route="/api/health",le="+Inf"}'
    assert after[inf] == after[latency]


@pytest.mark.slow
def test_speculation_hits_and_misses_are_counted_where_the_steps_are_asked() -> None:
    features = [[0.0, 1.0], [1.0, 0.0], [0.5, 0.5], [0.2, 0.8]]
    before = BeliefStep("ab" * 16, features, (), seed=3, group_names=("g", "h"))
    select = Selection.of("mutual_information", [(0, 1)], 1)
    pool = BeliefPool(1)
    pool.start()
    try:
        counts = [c.value() for c in (metrics.SPECULATION_HITS, metrics.SPECULATION_MISSES)]
        pool.speculate(before, (0, 1), select)
        pool.step(before.then((0, 1, "a"), select))  # an answer that was worked out ahead
        pool.speculate(before, (0, 1), select)
        pool.step(before.then((2, 3, "a"), select))  # a pair other than the one shown
        hits, misses = (c.value() for c in (metrics.SPECULATION_HITS, metrics.SPECULATION_MISSES))
        assert (hits - counts[0], misses - counts[1]) == (1, 1)
        deadline = time.monotonic() + 30
        while pool.queue_depth() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pool.queue_depth() == 0  # dropped branches come back too: nothing stays queued
    finally:
        pool.shutdown()


def test_a_dump_of_an_older_schema_restores_into_the_newest(
    tmp_path: Path, no_database_url: None, capsys: pytest.CaptureFixture[str]
) -> None:
    from datetime import UTC, datetime

    from alembic.script import ScriptDirectory
    from sqlalchemy import insert, select

    from backend.store.migrate import alembic_config, current_revision

    old = tmp_path / "old"
    (old / "scenes").mkdir(parents=True)
    url = _settings(old).resolved_database_url
    upgrade_database(url, "0003")  # a deployment of an earlier release
    engine = make_engine(url)
    try:
        scenes = reflect(engine).tables["scenes"]
        with engine.begin() as conn:
            conn.execute(insert(scenes).values(
                id="5c" * 16, name="old scene", created_at=datetime(2026, 1, 2, tzinfo=UTC),
                width=4, height=4, resolution=1.0, origin_x=0.0, origin_y=0.0, classes=["grass"],
                groups={"grass": ["grass"]}, lethal=[], fingerprint="f" * 64,
                array_file="scenes/old.npz", source="upload", source_detail={},
            ))  # fmt: skip
    finally:
        engine.dispose()
    (old / "scenes" / "old.npz").write_bytes(b"the old scene's arrays")
    archive = tmp_path / "old.tar.gz"
    assert main(["dump", "--out", str(archive), "--data-dir", str(old)]) == 0
    assert "schema revision 0003" in capsys.readouterr().out

    new = tmp_path / "new"
    assert main(["restore", str(archive), "--data-dir", str(new)]) == 0
    url = _settings(new).resolved_database_url
    head = ScriptDirectory.from_config(alembic_config(url)).get_current_head()
    assert head != "0003" and current_revision(url) == head
    assert f"schema revision {head}" in capsys.readouterr().out
    engine = make_engine(url)
    try:
        scenes = reflect(engine).tables["scenes"]
        with engine.connect() as conn:
            assert conn.execute(select(scenes.c.name)).scalars().all() == ["old scene"]
    finally:
        engine.dispose()
    assert (new / "scenes" / "old.npz").read_bytes() == b"the old scene's arrays"
