"""The wheel carries what ``serve`` needs, a fresh venv made from it serves and migrates, and
the image and the compose file run that same entry point with settings the service reads.

The wheel is built offline from a copy of the package's sources (nothing is
written into the source tree); the install is a new venv that sees the
dependencies already installed here through a ``.pth`` file, so ``backend``
itself can only come from the wheel. Docker does not run on every machine the
tests run on, so the Dockerfile and docker-compose.yml are read here and their
command is run outside Docker, with the compose file's own environment.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import sqlite3
import subprocess
import sys
import sysconfig
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import pytest
import yaml
from alembic.script import ScriptDirectory
from sqlalchemy.engine import make_url

from backend.store.migrate import alembic_config

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "setup.py", "README.md", "backend", "viewer", "frontend", "migrations")
"""What a build reads."""

pytestmark = pytest.mark.xdist_group("package")


def _tracked(directory: str) -> list[str]:
    """The files of ``directory`` in the source tree, relative to it (no caches)."""
    base = ROOT / directory
    return sorted(
        p.relative_to(base).as_posix()
        for p in base.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc"
    )


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel built from a copy of the sources, offline and without build isolation."""
    work = tmp_path_factory.mktemp("build")
    src = work / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=ignore)
        else:
            shutil.copy2(ROOT / name, src / name)
    dist = work / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
         "--no-index", "--wheel-dir", str(dist), str(src)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    (built,) = dist.glob("stealthnav-*.whl")
    return built


@pytest.mark.slow
def test_the_wheel_carries_the_pages_the_migrations_and_the_command(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
        scripts = z.read(entry_points).decode()
    pages = {f"backend/pages/{f}" for f in _tracked("frontend")}
    migrations = {f"backend/migrations/{f}" for f in _tracked("migrations")}
    assert {"backend/pages/label.html", "backend/pages/js/api.js", "backend/pages/css/base.css",
            "backend/migrations/env.py", "backend/migrations/script.py.mako",
            "backend/migrations/versions/0001_initial_schema.py"} <= pages | migrations  # fmt: skip
    missing = sorted((pages | migrations) - names)
    assert not missing, f"files of frontend/ or migrations/ not in the wheel: {missing}"
    assert not any(n.startswith(("frontend/", "migrations/")) for n in names)  # only inside
    assert "backend/resources.py" in names and "backend/cli.py" in names
    assert "stealthnav = backend.cli:main" in scripts


@pytest.mark.slow
def test_a_fresh_venv_from_the_wheel_serves_the_pages_and_migrates(
    wheel: Path, tmp_path: Path
) -> None:
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    new_site = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True, capture_output=True, text=True,
        ).stdout.strip()
    )  # fmt: skip
    # The dependencies installed here, seen as a plain directory: its own .pth files (the
    # editable install's finder among them) are not processed, so backend is the wheel's.
    (new_site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet",
         "--no-deps", "--no-index", str(wheel)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip

    from tests.e2e.live_server import free_port

    port = free_port()
    url = f"http://127.0.0.1:{port}"
    run_dir = tmp_path / "elsewhere"  # not the source tree
    run_dir.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("STEALTHNAV_", "PYTHON"))}
    env.pop("DATABASE_URL", None)
    env.update(STEALTHNAV_DEMO_SIZE="64", PYTHONUNBUFFERED="1")
    log = tmp_path / "serve.log"
    with log.open("wb") as out:
        process = subprocess.Popen(
            [str(venv / "bin" / "stealthnav"), "serve", "--data-dir", "./state",
             "--port", str(port), "--viewer-port", str(free_port())],
            cwd=run_dir, env=env, stdout=out, stderr=subprocess.STDOUT,
        )  # fmt: skip
        try:
            # A fresh install compiles the planner's kernels at its first start (no cache yet).
            deadline = time.monotonic() + 300
            while True:
                assert process.poll() is None, log.read_text()
                assert time.monotonic() < deadline, f"no answer in 300 s:\n{log.read_text()}"
                try:
                    if httpx.get(f"{url}/api/health", timeout=2).status_code == 200:
                        break
                except httpx.HTTPError:
                    time.sleep(0.25)
            label = httpx.get(f"{url}/label", timeout=10)
            assert label.status_code == 200
            assert label.content == (ROOT / "frontend" / "label.html").read_bytes()
            js = httpx.get(f"{url}/static/js/api.js", timeout=10)
            assert js.status_code == 200
            assert js.content == (ROOT / "frontend" / "js" / "api.js").read_bytes()
            assert len(httpx.get(f"{url}/api/scenes", timeout=10).json()) == 1  # the demo world
        finally:
            process.terminate()
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
    # The serving process says where its package is: the new venv's, not the source tree.
    line = next(ln for ln in log.read_text().splitlines() if "serving http://" in ln)
    assert f"from {new_site / 'backend'}" in line, line
    head = ScriptDirectory.from_config(alembic_config("sqlite://")).get_current_head()
    with sqlite3.connect(run_dir / "state" / "stealthnav.db") as db:
        (version,) = db.execute("SELECT version_num FROM alembic_version").fetchone()
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert version == head
    assert {"scenes", "sessions", "answers"} <= tables


# ---------------------------------------------------------------------- the image, on paper
def dockerfile_stages(path: Path) -> list[list[tuple[str, str]]]:
    """The Dockerfile's stages, each a list of (INSTRUCTION, arguments), continuations joined."""
    stages: list[list[tuple[str, str]]] = []
    pending = ""
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if not pending and (not line or line.startswith("#")):
            continue
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        line, pending = pending + line, ""
        instruction, _, args = line.partition(" ")
        if instruction.upper() == "FROM":
            stages.append([])
        stages[-1].append((instruction.upper(), args.strip()))
    return stages


def _one(stage: list[tuple[str, str]], instruction: str) -> str:
    found = [args for ins, args in stage if ins == instruction]
    assert len(found) == 1, f"{instruction}: {found}"
    return found[0]


def _accepted_env() -> set[str]:
    """Every environment variable the service's settings read (names are not case-sensitive)."""
    from pydantic import AliasChoices

    from backend.config import Settings

    prefix = str(Settings.model_config.get("env_prefix", ""))
    names = set()
    for name, field in Settings.model_fields.items():
        alias = field.validation_alias
        if isinstance(alias, AliasChoices):
            names.update(str(c).upper() for c in alias.choices)
        else:
            names.add(f"{prefix}{name}".upper())
    return names


def _compose() -> dict[str, Any]:
    return dict(yaml.safe_load((ROOT / "docker-compose.yml").read_text()))


def _api_services(compose: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {n: s for n, s in compose["services"].items() if s.get("build") == "."}


def _image_command(command: list[str] | None = None) -> list[str]:
    """What a container of the image runs: its ENTRYPOINT, then ``command`` or its CMD."""
    final = dockerfile_stages(ROOT / "Dockerfile")[-1]
    entry = json.loads(_one(final, "ENTRYPOINT"))
    return [*entry, *(command if command is not None else json.loads(_one(final, "CMD")))]


def _serve_args(argv: list[str]) -> Any:
    from backend.cli import build_parser

    assert argv[0] == "stealthnav", argv
    ns = build_parser().parse_args(argv[1:])
    assert ns.command == "serve"
    return ns


def test_the_image_installs_the_wheel_and_serves_as_a_user_with_a_health_check() -> None:
    stages = dockerfile_stages(ROOT / "Dockerfile")
    build, final = stages[0], stages[-1]
    assert all(_one(s, "FROM").split()[0] == "python:3.11-slim" for s in stages)
    copied = {args.split()[0] for ins, args in build if ins == "COPY"}
    copied |= {a for ins, args in build if ins == "COPY" for a in args.split()[:-1]}
    assert set(SOURCES) <= copied, f"the build stage lacks {set(SOURCES) - copied}"
    assert any("pip wheel" in args and "--no-deps" in args for ins, args in build if ins == "RUN")
    assert any("pip install" in a and ".whl" in a for ins, a in final if ins == "RUN")
    user = _one(final, "USER")
    assert user not in ("root", "0") and "useradd" in " ".join(a for i, a in final if i == "RUN")
    ns = _serve_args(_image_command())
    assert ns.host == "0.0.0.0"
    assert json.loads(_one(final, "VOLUME")) == [ns.data_dir]
    health = _one(final, "HEALTHCHECK")
    assert f"127.0.0.1:{ns.port}/api/health" in health
    env = " ".join(a for i, a in final if i == "ENV").split()
    names = {e.split("=", 1)[0] for e in env if "=" in e}
    stealthnav_names = {n for n in names if n.startswith("STEALTHNAV_")}
    assert stealthnav_names <= _accepted_env(), stealthnav_names - _accepted_env()
    # .dockerignore lets in exactly what the build stage copies.
    ignore = [ln.strip() for ln in (ROOT / ".dockerignore").read_text().splitlines()]
    assert "*" in ignore and {f"!{s}" for s in SOURCES} <= set(ignore)


def test_the_compose_files_processes_run_the_image_with_settings_the_service_reads() -> None:
    compose = _compose()
    services = compose["services"]
    apis = _api_services(compose)
    assert len(apis) >= 2 and {"db", "redis", "proxy"} <= set(services)
    assert services["db"]["image"].startswith("postgres:")
    accepted = _accepted_env()
    upstream = set(
        re.findall(
            r"^\s*server\s+(\S+?):(\d+)", (ROOT / "deploy/nginx.d/upstream.conf").read_text(), re.M
        )
    )
    for name, api in apis.items():
        ns = _serve_args(_image_command(api["command"]))
        assert ns.host == "0.0.0.0"
        mounts = {v.split(":")[1] for v in api["volumes"]}
        assert ns.data_dir in mounts, f"{name}: the data dir {ns.data_dir} is not a volume"
        assert (name, str(ns.port)) in upstream, f"nginx does not send requests to {name}"
        env = api["environment"]
        unread = set(env) - accepted
        assert not unread, f"{name} sets variables the service does not read: {unread}"
        database = make_url(env["DATABASE_URL"])
        assert database.drivername == "postgresql+psycopg" and database.host == "db"
        assert str(make_url(env["REDIS_URL"]).host) == "redis"
    assert len({v.split(":")[0] for a in apis.values() for v in a["volumes"]}) == len(apis)
    proxy = services["proxy"]
    mounts = dict(v.split(":")[:2] for v in proxy["volumes"])
    assert mounts["./deploy/nginx.conf"] == "/etc/nginx/conf.d/default.conf"
    # Its includes (stealthnav/...) are relative to nginx's main file, /etc/nginx/nginx.conf.
    assert mounts["./deploy/nginx.d"] == "/etc/nginx/stealthnav"
    included = set(
        re.findall(r"^\s*include\s+(\S+);", (ROOT / "deploy/nginx.conf").read_text(), re.M)
    )
    assert included == {f"stealthnav/{p.name}" for p in (ROOT / "deploy/nginx.d").glob("*.conf")}
    assert {n for n, _port in upstream} == set(apis)


@pytest.mark.slow
@pytest.mark.postgres
def test_the_compose_command_and_environment_serve_outside_docker(
    tmp_path: Path, postgres_schema_factory: Callable[[], str]
) -> None:
    """The compose file's command and environment, with its hosts pointed at this machine."""
    from tests.e2e.live_server import free_port

    database = postgres_schema_factory()
    api = next(iter(_api_services(_compose()).values()))
    argv = _image_command(api["command"])
    port = free_port()
    local = {"--data-dir": str(tmp_path / "data"), "--port": str(port), "--host": "127.0.0.1"}
    argv = [local.get(argv[i - 1], a) if i else a for i, a in enumerate(argv)]  # loopback only
    env = {k: v for k, v in os.environ.items() if not k.startswith(("STEALTHNAV_", "PYTHON"))}
    env.update({k: str(v) for k, v in api["environment"].items()})
    assert make_url(env["DATABASE_URL"]).drivername == make_url(database).drivername
    env.update(
        DATABASE_URL=database, REDIS_URL="redis://127.0.0.1:6379/0",
        STEALTHNAV_ADMIN_TOKEN="compose-admin", STEALTHNAV_DEMO_SIZE="64", PYTHONUNBUFFERED="1",
    )  # fmt: skip
    argv = [
        str(Path(sys.executable).parent / argv[0]),
        *argv[1:],
        "--viewer-port",
        str(free_port()),
    ]
    log = tmp_path / "serve.log"
    with log.open("wb") as out:
        process = subprocess.Popen(
            argv, cwd=tmp_path, env=env, stdout=out, stderr=subprocess.STDOUT
        )
        try:
            deadline = time.monotonic() + 180
            while True:
                assert process.poll() is None, log.read_text()
                assert time.monotonic() < deadline, f"no answer in 180 s:\n{log.read_text()}"
                try:
                    r = httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2,
                                  headers={"X-Request-ID": "from-the-proxy"})  # fmt: skip
                    if r.status_code == 200:
                        break
                except httpx.HTTPError:
                    time.sleep(0.25)
            assert r.headers["x-request-id"] == "from-the-proxy"
            admin = {"Authorization": "Bearer compose-admin"}
            assert (
                httpx.get(f"http://127.0.0.1:{port}/api/sessions", headers=admin).status_code == 200
            )
            assert (
                "stealthnav_http_requests_total"
                in httpx.get(f"http://127.0.0.1:{port}/api/metrics").text
            )
        finally:
            process.terminate()
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
    lines = [json.loads(ln) for ln in log.read_text().splitlines() if ln.startswith("{")]
    assert any(ln.get("request_id") == "from-the-proxy" for ln in lines)  # JSON, as compose asks
