"""``stealthnav simulate-study``: simulated annotators label a study through the API.

In this process over a data dir (the real app), and against a real ``stealthnav
serve`` over HTTP (``--url``).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from backend.cli import main
from tests.api.test_serve import Served, _token_printed

SMALL = ["--size", "64", "--annotators", "3", "--careless", "1", "--answers", "6",
         "--candidates", "5", "--seed", "1"]  # fmt: skip


def _report(out: str) -> dict[str, tuple[float, float, float]]:
    """Per annotator: (reliability, consistency or nan, alignment) as printed."""
    rows = {}
    for line in out.splitlines():
        m = re.match(r"(care\w+-\d)\s+\S+\s+([\d.]+)\s+([\d.]+|-)\s+(-?[\d.]+)$", line)
        if m:
            c = float("nan") if m.group(3) == "-" else float(m.group(3))
            rows[m.group(1)] = (float(m.group(2)), c, float(m.group(4)))
    return rows


def test_simulate_study_in_process_prints_the_pooled_model(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("STEALTHNAV_BELIEF_WORKERS", "0")
    monkeypatch.setenv("STEALTHNAV_STUDY_FIT_WORKERS", "0")  # fits in a thread, as beliefs
    for key in ("STEALTHNAV_ADMIN_TOKEN", "DATABASE_URL"):
        monkeypatch.delenv(key, raising=False)
    assert main(["simulate-study", "--data-dir", str(tmp_path), *SMALL,
                 "--conditions", "mi=mutual_information,r=random"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "true weights:" in out and "pooled weights (metres features): " in out
    # The truth also in the pooled weights' terms (minus costs per metre, the cheapest 1),
    # feature for feature, so a person can set the two lines side by side.
    pooled_line = re.search(r"pooled weights \(metres features\): (.*)", out)
    truth_line = re.search(r"true weights in those terms: +(.*)", out)
    assert pooled_line and truth_line
    pooled = dict(kv.split("=") for kv in pooled_line.group(1).split(", "))
    truth = {g: float(v) for g, v in (kv.split("=") for kv in truth_line.group(1).split(", "))}
    assert set(truth) == set(pooled)
    assert max(truth.values()) == -1.0 and min(truth.values()) >= -3.0
    assert re.search(r"pooled alignment -?[\d.]+ over 18 answers", out)
    rows = _report(out)
    assert set(rows) == {"careful-1", "careful-2", "careless-1"}
    assert all(0 <= r <= 1 and -1 <= a <= 1 for r, _, a in rows.values())
    assert re.search(r"Krippendorff's alpha (-?[\d.]+|-) over \d+ pairs", out)
    assert "r " in out and "mi " in out  # both conditions were assigned
    assert (tmp_path / "stealthnav.db").exists()  # the study is kept in the data dir


def test_simulate_study_refuses_what_cannot_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("STEALTHNAV_ADMIN_TOKEN", raising=False)
    assert main(["simulate-study", "--annotators", "2", "--careless", "3"]) == 2
    assert "--careless" in capsys.readouterr().err
    assert main(["simulate-study", "--conditions", "mi"]) == 2
    assert "NAME=ACQUISITION" in capsys.readouterr().err
    assert main(["simulate-study", "--url", "http://127.0.0.1:9"]) == 2
    assert "admin token" in capsys.readouterr().err


@pytest.mark.slow
def test_simulate_study_against_a_running_server(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    served = Served(tmp_path / "data", tmp_path / "serve.log")
    try:
        token = _token_printed(served.log)
        assert token
        # The served demo world is 64 cells, seed 1: the annotators judge on the same world.
        assert main(["simulate-study", "--url", served.url, "--admin-token", token,
                     *SMALL]) == 0  # fmt: skip
        rows = _report(capsys.readouterr().out)
        assert set(rows) == {"careful-1", "careful-2", "careless-1"}
        wrong = main(["simulate-study", "--url", served.url, "--admin-token", token,
                      *SMALL[:-2], "--seed", "2"])  # fmt: skip
        assert wrong == 2 and "is not the world" in capsys.readouterr().err
    finally:
        served.stop()
