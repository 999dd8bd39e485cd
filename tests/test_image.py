"""The Dockerfile built and run for real, where a Docker daemon answers (skipped elsewhere).

The image is built from the source tree (``make image`` does the same), and a container of it
runs with no network but its own loopback: the image's own health check must pass, it serves
the pages, and its processes are not root's.
"""

from __future__ import annotations

import shutil
import subprocess
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("image")]


def _docker(
    *args: str, timeout: float = 60, check: bool = True
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["docker", *args], capture_output=True, text=True, timeout=timeout, check=check
    )


@pytest.fixture(scope="module")
def image() -> Iterator[str]:
    """The image of the Dockerfile, tagged for this run; removed at the end."""
    if shutil.which("docker") is None:
        pytest.skip("No docker command on this machine")
    info = _docker("info", "--format", "{{.ServerVersion}}", check=False, timeout=30)
    if info.returncode != 0:
        pytest.skip(f"No Docker daemon answers: {info.stderr.strip()}")
    tag = f"stealthnav-test:{uuid.uuid4().hex[:8]}"
    # The host's network for the build's pip, which also works where Docker has no bridge.
    built = _docker("build", "--network", "host", "-t", tag, str(ROOT), check=False, timeout=3600)
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    yield tag
    _docker("rmi", "-f", tag, check=False)


def _in(container: str, *argv: str) -> str:
    return _docker("exec", container, *argv, timeout=30).stdout


def test_the_image_passes_its_health_check_serves_the_pages_and_runs_as_a_user(
    image: str,
) -> None:
    name = f"stealthnav-test-{uuid.uuid4().hex[:8]}"
    _docker("run", "-d", "--name", name, "--network", "none",
            "-e", "STEALTHNAV_DEMO_SIZE=64", "-e", "STEALTHNAV_ADMIN_TOKEN=image-admin", image)  # fmt: skip
    try:
        deadline = time.monotonic() + 300  # the start period the Dockerfile allows, and more
        while True:
            state = _docker("inspect", "-f", "{{.State.Status}} {{.State.Health.Status}}", name)
            status, health = state.stdout.split()
            logs = _docker("logs", "--tail", "30", name, check=False)
            assert status == "running", logs.stdout + logs.stderr
            if health == "healthy":
                break
            assert health != "unhealthy", logs.stdout + logs.stderr
            assert time.monotonic() < deadline, f"not healthy in 300 s:\n{logs.stderr}"
            time.sleep(2)
        fetch = "import sys, urllib.request; sys.stdout.buffer.write(urllib.request.urlopen('http://127.0.0.1:8000/label').read())"
        label = subprocess.run(
            ["docker", "exec", name, "python", "-c", fetch],
            capture_output=True, timeout=30, check=True,
        ).stdout  # fmt: skip
        assert label == (ROOT / "frontend" / "label.html").read_bytes()
        assert _in(name, "id", "-un").strip() == "stealthnav"
        uids = _in(name, "python", "-c", "print(open('/proc/1/status').read())")
        real, effective = next(ln for ln in uids.splitlines() if ln.startswith("Uid:")).split()[1:3]
        assert real != "0" and effective != "0"  # the server itself, PID 1, is not root
    finally:
        _docker("rm", "-f", name, check=False)
