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


def test_simulate_with_a_person_like_annotator_reports_the_planned_missions_regret(
    capsys: pytest.CaptureFixture[str],
) -> None:
    rc = main(["simulate", "--size", "64", "--queries", "6", "--candidates", "8", "--seed", "1",
               "--annotator", "person", "--lapse", "0.1", "--threshold", "0.02"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0
    steps = re.findall(r"^\s*(\d+)\s+pair .* -> (a|b|equal|skip)\s+in\s+([0-9.]+) s", out, re.M)
    assert [int(n) for n, _, _ in steps] == [1, 2, 3, 4, 5, 6]
    assert all(float(t) > 0 for _, _, t in steps)
    regret = re.search(r"after 6 answers: the planned mission's regret (-?[0-9.]+) %", out)
    assert regret is not None and float(regret.group(1)) >= 0.0
    assert "rationality" in out and "(inferred)" in out


def test_simulate_refuses_the_new_learner_with_the_thesis_expert(
    capsys: pytest.CaptureFixture[str],
) -> None:
    rc = main(["simulate", "--size", "64", "--queries", "2", "--learner", "default"])
    assert rc == 2
    assert "--annotator person" in capsys.readouterr().err


def test_simulate_takes_the_learner_options_of_a_session(
    capsys: pytest.CaptureFixture[str],
) -> None:
    rc = main(["simulate", "--size", "64", "--queries", "4", "--candidates", "8", "--seed", "1",
               "--annotator", "person", "--batch", "medoids", "--batch-size", "2",
               "--acquisition", "mutual_information",
               "--user-model", '{"lapse": 0.2, "infer_beta": false}'])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0
    assert "learner: default (metres features, mutual_information, medoids batches of 2)" in out
    assert "rationality 20.0;" in out  # fixed at the prior's centre: not inferred
    # The thesis's expert with the thesis's learner and another annotator model.
    rc = main(["simulate", "--size", "64", "--queries", "3", "--candidates", "6", "--seed", "2",
               "--user-model", '{"lapse": 0.1}', "--acquisition", "random"])  # fmt: skip
    assert rc == 0
    assert len(re.findall(r"^\s*\d+\s+pair .* alignment", capsys.readouterr().out, re.M)) == 3


@pytest.mark.parametrize(
    ("flags", "words"),
    [
        (["--user-model", "{lapse: 1}"], "--user-model is not JSON"),
        (["--user-model", '{"lapse": 2}'], "user_model.lapse must be in [0, 1)"),
        (["--user-model", '{"steepness": 2}'], "Unknown user_model setting(s) steepness"),
        (["--batch-size", "3"], "needs a batch method"),
        (["--features", "metres"], "--annotator person"),
        (["--batch", "dpp"], "--annotator person"),
    ],
)
def test_simulate_refuses_bad_learner_options(
    capsys: pytest.CaptureFixture[str], flags: list[str], words: str
) -> None:
    rc = main(["simulate", "--size", "64", "--queries", "2", *flags])
    assert rc == 2
    assert words in capsys.readouterr().err
