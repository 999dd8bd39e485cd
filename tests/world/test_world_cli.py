"""``stealthnav demo-world`` and ``stealthnav world-info``, run in-process through ``main``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from backend.cli import main
from backend.world import DEFAULT_CLASSES, THESIS_CLASSES
from backend.world.demo import demo_world
from backend.world.formats import load_npz, save_ros_bundle, save_semantic_image


def test_demo_world_writes_the_same_world_as_the_library(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, png = tmp_path / "w.npz", tmp_path / "w.png"
    assert (
        main(["demo-world", "--size", "64", "--seed", "1", "--out", str(out), "--png", str(png)])
        == 0
    )
    printed = capsys.readouterr().out
    assert "64 x 64 cells" in printed and f"{len(DEFAULT_CLASSES)} classes" in printed
    w = load_npz(out)
    assert np.array_equal(w.labels, demo_world(seed=1, size=64).labels)
    assert all(c in w.classes for c in THESIS_CLASSES)
    with Image.open(png) as im:
        assert im.size == (64, 64)


def test_demo_world_refuses_a_bad_size_with_one_sentence(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["demo-world", "--size", "10", "--out", str(tmp_path / "w.npz")]) == 2
    err = capsys.readouterr().err
    assert "64..2048" in err and "Traceback" not in err
    assert not (tmp_path / "w.npz").exists()


def test_world_info_summarises_each_format(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    w = demo_world(seed=2, size=64)
    npz = tmp_path / "w.npz"
    assert main(["demo-world", "--size", "64", "--seed", "2", "--out", str(npz)]) == 0
    capsys.readouterr()
    zip_path = save_ros_bundle(w, tmp_path / "w.zip")
    png, legend = save_semantic_image(w, tmp_path / "s.png", tmp_path / "s.json")
    for args in ([str(npz)], [str(zip_path)], [str(png), "--legend", str(legend)]):
        assert main(["world-info", *args]) == 0
        out = capsys.readouterr().out
        assert "64 x 64 cells at 1 m" in out
        assert "class shares:" in out and "grass" in out and "%" in out
        assert "tree_bush: tree, bush" in out
        assert "lethal: building" in out


def test_world_info_on_a_broken_file_says_what_is_wrong(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "broken.npz"
    bad.write_bytes(b"not a zip at all")
    assert main(["world-info", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "is not a .npz archive" in err and "Traceback" not in err
    assert main(["world-info", str(tmp_path / "s.png")]) == 2
    assert "needs its legend" in capsys.readouterr().err
