"""The ``stealthnav costmap`` and ``stealthnav plan`` commands on a small saved world."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from backend.cli import main
from backend.planning import build_costmap
from backend.world.formats import save_npz

WEIGHTS = "tree=0.2,building=-1,water=-0.6,sand=0,rock=0.2,grass=0.6,road=1"


@pytest.fixture
def world_file(make_flat_world, tmp_path: Path) -> tuple[Path, object]:
    world = make_flat_world(
        20,
        30,
        cells={"building": [(r, 12) for r in range(14)], "road": [(19, c) for c in range(30)]},
    )
    path = tmp_path / "w.npz"
    save_npz(world, path)
    return path, world


def test_costmap_command_writes_every_output(world_file, tmp_path: Path, capsys) -> None:
    path, world = world_file
    out = tmp_path / "out"
    out.mkdir()
    rc = main(
        [
            "costmap", str(path), "--trav-weights", WEIGHTS, "--context", "traverse",
            "--out-png", str(out / "c.png"), "--out-npy", str(out / "c.npy"), "--out-ros", str(out / "ros"),
        ]
    )  # fmt: skip
    assert rc == 0
    assert "14 lethal" in capsys.readouterr().out
    values = np.load(out / "c.npy")
    np.testing.assert_array_equal(values, build_costmap(world, traversability=_weights()).values)
    with Image.open(out / "c.png") as im:
        assert im.size == (30, 20)
    meta = yaml.safe_load((out / "ros" / "costmap.yaml").read_text())
    assert meta["image"] == "costmap.pgm" and meta["resolution"] == 1.0


def test_plan_command_prints_metrics_and_draws_the_path(world_file, tmp_path: Path, capsys) -> None:
    path, _ = world_file
    png = tmp_path / "p.png"
    rc = main(
        ["plan", str(path), "--trav-weights", WEIGHTS, "--start", "2.5", "17.5", "--goal", "27.5", "17.5",
         "--out-png", str(png)]
    )  # fmt: skip
    assert rc == 0
    out = capsys.readouterr().out
    assert "length_m" in out and "failure               none" in out
    with Image.open(png) as im:
        assert (np.asarray(im) == 255).all(axis=2).sum() > 25


def test_commands_report_user_errors_in_one_line(world_file, capsys) -> None:
    path, _ = world_file
    assert main(["plan", str(path), "--start", "12.5", "10.5", "--goal", "27.5", "17.5"]) == 2
    assert "start [12.5, 10.5]" in capsys.readouterr().err
    assert main(["costmap", str(path), "--trav-weights", "tree:1"]) == 2
    assert "GROUP=WEIGHT" in capsys.readouterr().err
    assert main(["costmap", str(path), "--trav-weights", "tree=1"]) == 2
    assert "missing group" in capsys.readouterr().err


def _weights() -> dict[str, float]:
    return {k: float(v) for k, v in (item.split("=") for item in WEIGHTS.split(","))}
