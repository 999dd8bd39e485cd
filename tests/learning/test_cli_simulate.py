"""`stealthnav simulate`: a simulated labelling session from the shell."""

from __future__ import annotations

import re

import pytest

from backend.cli import main


def test_simulate_prints_the_alignment_after_each_answer(
    capsys: pytest.CaptureFixture[str],
) -> None:
    rc = main(["simulate", "--size", "64", "--queries", "4", "--candidates", "8", "--seed", "2",
               "--true-weights", "grass=1,road=0.5,water=-1"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0
    steps = re.findall(r"^\s*(\d+)\s+pair .* alignment (-?[0-9.]+)", out, re.M)
    assert [int(n) for n, _ in steps] == [1, 2, 3, 4]
    assert all(-1.0 <= float(a) <= 1.0 for _, a in steps)
    assert "centred (sum zero)" in out


def test_simulate_refuses_unknown_groups(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["simulate", "--size", "64", "--queries", "2", "--true-weights", "lava=1"])
    assert rc == 2
    assert "Unknown group(s) lava" in capsys.readouterr().err
