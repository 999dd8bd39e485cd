"""The wheel carries what ``serve`` needs, and a fresh venv made from it serves and migrates.

The wheel is built offline from a copy of the package's sources (nothing is
written into the source tree); the install is a new venv that sees the
dependencies already installed here through a ``.pth`` file, so ``backend``
itself can only come from the wheel.
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
import sys
import sysconfig
import time
import zipfile
from pathlib import Path

import httpx
import pytest
from alembic.script import ScriptDirectory

from backend.store.migrate import alembic_config

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "setup.py", "README.md", "backend", "viewer", "frontend", "migrations")
"""What a build reads."""

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("package")]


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
            deadline = time.monotonic() + 180
            while True:
                assert process.poll() is None, log.read_text()
                assert time.monotonic() < deadline, f"no answer in 180 s:\n{log.read_text()}"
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
