"""The evaluation's path-following check: every plan driven with and without inflation, and its table.

A real mission on a hand-made corridor (the plan without inflation hugs the
inner corner and the footprint scrapes it; with inflation it does not), the
aggregation over missions and seeds on hand-made results (exact numbers), and
the report's table.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from backend.evaluation import EvaluationConfig, summarise
from backend.evaluation.experiment import THESIS_REFERENCE, Mission, run_mission
from backend.evaluation.report import _execution_section
from backend.world import World


@pytest.fixture
def corridor_mission(make_flat_world: Callable[..., World]) -> tuple[World, Mission]:
    """An L-shaped corridor 5 m wide between buildings, 0.5 m cells; the adversary in it."""
    walls = np.ones((60, 60), bool)
    walls[40:50, 5:50] = False  # the east-west leg
    walls[5:50, 40:50] = False  # the north-south leg
    world = make_flat_world(
        60, 60, cells={"building": [tuple(rc) for rc in np.argwhere(walls)]}, resolution=0.5
    )
    start, goal, adversary = (world.grid.cell_to_world(*rc) for rc in ((45, 7), (7, 45), (45, 30)))
    return world, Mission(start=start, goal=goal, adversary=adversary, box=(0, 60, 0, 60))


def test_a_mission_is_driven_with_and_without_inflation_in_every_context(
    corridor_mission: tuple[World, Mission],
) -> None:
    world, mission = corridor_mission
    w = np.where(np.array(world.group_names) == "grass", 1.0, -1.0)
    models = {name: {"traversability": w, "concealment": -w, "features": "thesis"}
              for name in ("true", "pbirl", "ioc")}  # fmt: skip
    out = run_mission(world, mission, models, EvaluationConfig(path_plots=0))
    assert set(out["execution"]) == {"traverse", "conceal", "balance"}
    for context, rows in out["execution"].items():
        assert set(rows) == set(models)
        for row in rows.values():
            for side in ("with", "without"):
                run = row[side]
                assert run["planned"] and run["completed"], (context, side, run)
                assert run["keepout_entries"] == 0
                assert run["time_s"] > run["distance_m"] / 1.5  # never faster than top speed
    traverse = out["execution"]["traverse"]["pbirl"]
    # Without inflation the plan hugs the inner corner: the footprint scrapes the building.
    assert traverse["without"]["collided"] and traverse["without"]["collisions"] >= 1
    assert traverse["without"]["collided_with"] == ["building"]
    assert traverse["without"]["min_clearance_m"] == 0.0
    # With it the robot keeps off the walls.
    assert not traverse["with"]["collided"] and traverse["with"]["collisions"] == 0
    assert traverse["with"]["min_clearance_m"] > 0.1
    # The inflation ablation reads the same plans without inflation.
    assert out["inflation"]["pbirl"]["without"]["touches"] is True
    assert out["inflation"]["pbirl"]["with"]["touches"] is False


def test_a_mission_with_no_plan_is_a_run_that_did_not_arrive(
    corridor_mission: tuple[World, Mission],
) -> None:
    world, mission = corridor_mission
    # A wall across the north-south leg: no path to the goal, with or without inflation.
    labels = world.labels.copy()
    labels[20, 40:50] = world.classes.index("building")
    walled = World(classes=world.classes, labels=labels, object_height=world.object_height,
                   lethal=world.lethal, groups=world.groups, resolution=world.resolution)  # fmt: skip
    w = np.ones(world.n_groups)
    models = {"true": {"traversability": w, "concealment": w, "features": "thesis"}}
    out = run_mission(walled, mission, models, EvaluationConfig(path_plots=0))
    run = out["execution"]["traverse"]["true"]["with"]
    assert run["planned"] is False and run["completed"] is False and run["error"]


def _run(
    completed: bool, collisions: int, clearance: float | None, time_s: float
) -> dict[str, Any]:
    return {"completed": completed, "planned": True, "collided": collisions > 0,
            "collisions": collisions, "keepout_entries": 0, "collided_with": [],
            "min_clearance_m": clearance, "clearance_horizon_m": 3.0, "time_s": time_s,
            "distance_m": time_s}  # fmt: skip


def _mission(without: dict[str, Any], with_: dict[str, Any]) -> dict[str, Any]:
    contexts = {
        c: {m: {"length_m": 10.0, "failure": None, "regret": 0.0} for m in ("true", "pbirl", "ioc")}
        for c in ("traverse", "conceal", "balance")
    }
    execution = {
        c: {m: {"without": without, "with": with_} for m in ("true", "pbirl", "ioc")}
        for c in ("traverse", "conceal", "balance")
    }
    return {"contexts": contexts, "execution": execution}


def _results(seeds: list[list[dict[str, Any]]]) -> dict[str, Any]:
    return {"models": ["true", "pbirl", "ioc"], "seeds": [
        {"missions": missions, "alignment": {}, "normalised_alignment": {}} for missions in seeds
    ]}  # fmt: skip


def test_the_check_is_summarised_per_seed_then_over_seeds() -> None:
    unplanned = {"completed": False, "planned": False, "error": "no path"}
    seeds = [
        # seed 0: one collision in two runs without inflation; none with it, one far from all
        [_mission(_run(True, 2, 0.0, 40.0), _run(True, 0, 0.5, 44.0)),
         _mission(_run(True, 0, 0.3, 60.0), _run(True, 0, None, 64.0))],
        # seed 1: a run that did not arrive, and a mission with no plan without inflation
        [_mission(_run(False, 1, 0.0, 90.0), _run(True, 0, 0.4, 50.0)),
         _mission(unplanned, _run(True, 0, 0.6, 30.0))],
    ]  # fmt: skip
    e = summarise(_results(seeds))["execution"]["traverse"]["pbirl"]
    assert e["without"]["completed"] == [1.0, 0.0]
    assert e["without"]["collided"] == [0.5, 1.0]  # of the planned runs
    assert e["without"]["collisions"] == [1.0, 1.0]
    assert e["without"]["clearance_m"] == pytest.approx([0.15, 0.0])
    assert e["without"]["least_clearance_m"] == [0.0]
    assert e["without"]["time_s"] == [50.0]  # seed 1 has no run that arrived
    assert e["without"]["runs"] == 4
    assert e["with"]["completed"] == [1.0, 1.0] and e["with"]["collided"] == [0.0, 0.0]
    # A run that came near no obstacle counts as the clearance horizon, 3 m.
    assert e["with"]["clearance_m"] == pytest.approx([1.75, 0.5])
    assert e["with"]["least_clearance_m"] == [0.4]
    assert e["with"]["time_s"] == [54.0, 40.0]


def test_results_without_the_check_summarise_to_nothing() -> None:
    missions = [_mission(_run(True, 0, 0.5, 10.0), _run(True, 0, 0.5, 10.0))]
    for m in missions:
        del m["execution"]
    assert summarise(_results([missions]))["execution"] == {}


def test_the_report_has_the_path_following_table() -> None:
    seeds = [[_mission(_run(True, 2, 0.0, 40.0), _run(True, 0, 0.5, 44.0))]]
    summary = summarise(_results(seeds))
    md = "\n".join(_execution_section(summary["execution"], THESIS_REFERENCE))
    assert md.startswith("## Path following — collisions (Table 5.2)")
    lines = [line for line in md.splitlines() if line.startswith("| traverse | PbIRL |")]
    assert lines == [
        "| traverse | PbIRL | without | 100.0% | 100.0% | 2.00 | 0.00 | 0.00 | 0.00 | 40.0 |",
        "| traverse | PbIRL | with | 100.0% | 0.0% | 0.00 | 0.00 | 0.50 | 0.50 | 44.0 |",
    ]
    rows = [line for line in md.splitlines() if line.startswith("| ") and "context" not in line]
    assert len(rows) == 3 * 3 * 2  # contexts x models x with and without inflation
    assert "66.7%" in md  # the thesis's own collisions are quoted


def test_the_check_can_be_left_out(corridor_mission: tuple[World, Mission]) -> None:
    world, mission = corridor_mission
    w = np.ones(world.n_groups)
    models = {"true": {"traversability": w, "concealment": w, "features": "thesis"}}
    config = EvaluationConfig(path_plots=0, execution=False)
    out = run_mission(world, mission, models, config)
    assert "execution" not in out
    assert out["inflation"]["true"]["without"]["touches"] is True  # the ablation plans its own
