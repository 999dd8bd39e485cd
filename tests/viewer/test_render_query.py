"""``stealthnav render-query``: a pair of real candidates written as a playable recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from backend.cli import main
from backend.planning import modified_hausdorff
from backend.world.demo import demo_world
from viewer.pair import candidate_pair
from viewer.recording import read_recording
from viewer.scene import A_COLOR, B_COLOR


def test_render_query_writes_a_recording_of_two_different_candidates(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "scene.viser"
    rc = main(
        ["render-query", "--world", "demo", "--size", "64", "--start", "8", "10",
         "--goal", "55", "52", "--adversary", "32", "36", "--candidates", "4", "--out", str(out)]
    )  # fmt: skip
    assert rc == 0
    assert "concealment pair" in capsys.readouterr().out
    _, messages = read_recording(out.read_bytes())
    lines = {m.name: m.body["props"] for m in messages if m.type == "LineSegmentsMessage"}
    assert lines["/trajectories/a"]["colors"].tolist() == list(A_COLOR)
    assert lines["/trajectories/b"]["colors"].tolist() == list(B_COLOR)
    a = lines["/trajectories/a"]["points"].reshape(-1, 2, 3)
    b = lines["/trajectories/b"]["points"].reshape(-1, 2, 3)
    # Both start at the start and end at the goal (scene frame: the map's middle is 0, 0).
    for seg in (a, b):
        assert np.allclose(seg[0, 0, :2], np.array([8.5, 10.5]) - 32.0, atol=0.01)
        assert np.allclose(seg[-1, 1, :2], np.array([55.5, 52.5]) - 32.0, atol=0.01)
    assert not np.array_equal(a, b) or len(a) != len(b)


def test_render_query_names_a_start_off_the_map(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(
        ["render-query", "--world", "demo", "--size", "64", "--start", "-3", "10",
         "--goal", "55", "52", "--out", str(tmp_path / "x.viser")]
    )  # fmt: skip
    assert rc == 2
    assert "start" in capsys.readouterr().err
    assert not (tmp_path / "x.viser").exists()


def test_the_pair_is_the_most_different_of_the_candidates() -> None:
    from backend.learning import make_candidates

    world = demo_world(seed=1, size=64)
    pair = candidate_pair(world, (8.5, 10.5), (55.5, 52.5), k=5, seed=3)
    cands = make_candidates(world, (8.5, 10.5), (55.5, 52.5), k=5, seed=3).trajectories
    distances = [
        modified_hausdorff(p.cells, q.cells) for i, p in enumerate(cands) for q in cands[i + 1 :]
    ]
    assert pair.mode == "traversability" and pair.n_candidates == len(cands)
    assert pair.distance_m == pytest.approx(max(distances))
    assert pair.distance_m > 0
