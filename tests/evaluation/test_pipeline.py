"""The evaluation pipeline end to end on a tiny world, and its aggregation on hand-made results."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from backend.evaluation import EvaluationConfig, run_evaluation, summarise, write_report
from backend.evaluation.experiment import expert_weights, true_weights
from backend.evaluation.report import _spread
from backend.world import World

TINY = EvaluationConfig(
    seeds=1,
    missions=2,
    queries=3,
    candidates=4,
    pools=1,
    pool_min_m=15.0,
    pool_max_m=35.0,
    demonstrations=2,
    demo_seconds=10.0,
    belief_samples=60,
    mission_min_m=15.0,
    mission_max_m=40.0,
    adversary_min_m=12.0,
    adversary_max_m=25.0,
    margin_m=8.0,
    ioc_curve=(1,),
    path_plots=1,
)


# The tests reading the run go to one test process, which makes it once.
ON_THE_RUN = pytest.mark.xdist_group("evaluation_tiny_run")


@pytest.fixture(scope="module")
def tiny_run(demo_world_64: World, tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    results = run_evaluation(demo_world_64, TINY)
    out = tmp_path_factory.mktemp("evaluation")
    write_report(results, out, world=demo_world_64)
    return results, out


@pytest.mark.slow
@ON_THE_RUN
def test_the_pipeline_writes_the_report_plots_and_json(tiny_run: tuple[dict, Path]) -> None:
    results, out = tiny_run
    names = {p.name for p in out.iterdir()}
    assert {"report.md", "results.json", "alignment.png", "paths_mission_1.png"} <= names
    report = (out / "report.md").read_text()
    for heading in (
        "Table 5.1",
        "Table 5.3",
        "Table 5.4",
        "Regret",
        "Human effort",
        "length feature",
        "Path following — collisions (Table 5.2)",
    ):
        assert heading in report
    # The thesis's own figures are quoted.
    for figure in ("99.3%", "49.97%", "55.16 m", "97.56 m", "60 answers", "10 demonstrations"):
        assert figure in report
    loaded = json.loads((out / "results.json").read_text())
    execution = loaded["summary"]["execution"]
    assert set(execution) == {"traverse", "conceal", "balance"}
    for by_model in execution.values():
        assert {"true", "pbirl", "ioc"} <= set(by_model)
        for sides in by_model.values():
            assert sides["with"]["runs"] == sides["without"]["runs"] == TINY.missions
    assert len(loaded["seeds"]) == 1
    assert len(loaded["seeds"][0]["missions"]) == 2
    assert "summary" in loaded


@pytest.mark.slow
@ON_THE_RUN
def test_every_mission_is_scored_against_the_true_plan(tiny_run: tuple[dict, Path]) -> None:
    results, _ = tiny_run
    for seed in results["seeds"]:
        assert seed["pbirl"]["traversability"]["answers"] == TINY.queries
        assert len(seed["pbirl"]["concealment"]["alignment_curve"]) == TINY.queries
        assert seed["ioc"]["traversability"]["demonstrations"] == TINY.demonstrations
        for mission in seed["missions"]:
            for context in ("traverse", "conceal", "balance"):
                rows = mission["contexts"][context]
                assert rows["true"]["regret"] == pytest.approx(0.0)
                for model in ("pbirl", "ioc"):
                    if rows[model]["failure"] is None:
                        # Nothing beats planning with the true weights on the true costmap.
                        assert rows[model]["regret"] >= -1e-9
                        assert 0.0 <= rows[model]["unconcealed_fraction"] <= 1.0


def test_true_weights_follow_the_base_values_on_the_demo_groups(demo_world_64: World) -> None:
    w = true_weights(demo_world_64, np.random.default_rng(0), spread=0.0)
    names = demo_world_64.group_names
    t = dict(zip(names, w["traversability"], strict=True))
    c = dict(zip(names, w["concealment"], strict=True))
    assert t["road"] > t["grass"] > t["water"]
    assert c["building_sidewalk_wall_fence"] > c["grass"] >= 0.0
    for v in w.values():
        assert np.linalg.norm(v) == pytest.approx(1.0)


def test_expert_weighs_length_only_for_traversability() -> None:
    w = np.array([1.0, -1.0, 0.0])
    assert expert_weights(w, "traversability")[-1] == pytest.approx(-1.6 / 2.2 * 2.0)
    assert expert_weights(w, "concealment")[-1] == 0.0
    np.testing.assert_array_equal(expert_weights(w, "concealment")[:3], w)


def test_summary_means_over_missions_then_spreads_over_seeds() -> None:
    def mission(length: float, failure: str | None = None) -> dict:
        row = {"length_m": length, "unconcealed_fraction": 0.5, "failure": failure, "regret": 0.1}
        return {"contexts": {"traverse": {"true": row, "pbirl": row, "ioc": row}}}

    results = {
        "models": ["true", "pbirl", "ioc"],
        "seeds": [
            {"missions": [mission(10.0), mission(20.0)], "alignment": {}, "normalised_alignment": {}},
            {"missions": [mission(30.0), mission(99.0, "no path")], "alignment": {}, "normalised_alignment": {}},
        ],
    }  # fmt: skip
    s = summarise(results)
    assert s["traverse"]["ioc"]["length_m"] == [15.0, 30.0]  # failed paths have no distance
    assert s["traverse"]["ioc"]["failure_rate"] == [0.0, 0.5]
    assert _spread([15.0, 30.0]) == "22.5 ± 10.6"
    assert _spread([0.25], scale=100, unit="%") == "25.0%"
    assert _spread([]) == "–"


def test_evaluate_command_rejects_bad_counts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from backend.cli import main

    assert main(["evaluate", "--world", "demo", "--seeds", "0", "--out", str(tmp_path)]) == 2
    assert "--seeds must be at least 1" in capsys.readouterr().err
    assert main(["evaluate", "--world", "demo", "--missions", "0", "--out", str(tmp_path)]) == 2
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_a_person_like_annotator_trains_both_learners_on_their_own_costmap(
    demo_world_64: World, tmp_path: Path
) -> None:
    from dataclasses import replace

    from backend.evaluation.report import render_overview

    results = run_evaluation(demo_world_64, replace(TINY, annotator="person"))
    seed = results["seeds"][0]
    # The person's costmaps are metres weights: groups, then ungrouped (or relief, exposed).
    assert len(seed["person_weights"]["traversability"]) == demo_world_64.n_groups + 1
    assert len(seed["person_weights"]["concealment"]) == demo_world_64.n_groups + 2
    assert seed["pbirl"]["traversability"]["features"] == "metres"
    assert seed["ioc"]["concealment"]["features"] == "metres"
    for mission in seed["missions"]:
        true_row = mission["contexts"]["conceal"]["true"]
        assert true_row["regret"] == pytest.approx(0.0)
        for name in ("pbirl", "ioc"):
            row = mission["contexts"]["traverse"][name]
            assert row["regret"] is None or row["regret"] >= -1e-9
    written = write_report(results, tmp_path, world=demo_world_64)
    text = written["report"].read_text()
    assert "person-like annotator" in text
    overview = render_overview({"person": results}, {"person": "report.md"})
    assert "| traverse | regret |" in overview and "PbIRL at least as good" in overview
