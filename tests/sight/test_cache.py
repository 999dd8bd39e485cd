"""The visibility cache (keys, bounds, concurrency) and the .npz round trip."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from backend.sight import (
    Visibility,
    VisibilityCache,
    expected_visibility,
    load_visibility,
    save_visibility,
    visibility,
)


@pytest.fixture
def world(make_flat_world: Callable[..., Any]) -> Any:
    return make_flat_world(16, 16, cells={"tree": [(5, 5), (6, 9)]}, heights={"tree": 6.0})


def test_points_in_one_cell_with_equal_parameters_share_one_result(world: Any) -> None:
    cache = VisibilityCache()
    a = visibility(world, [3.2, 12.9], cache=cache)
    b = visibility(world, [3.9, 12.1], cache=cache)  # same cell (row 3, col 3)
    assert a is b and (cache.hits, cache.misses) == (1, 1)
    c = visibility(world, [3.2, 12.9], eye_height=2.0, cache=cache)
    d = visibility(world.replace(name="renamed"), [3.2, 12.9], cache=cache)  # same content
    e = visibility(world.replace(object_height=world.object_height * 2), [3.2, 12.9], cache=cache)
    assert c is not a and d is a and e is not a
    assert len(cache) == 3


def test_the_cache_is_bounded_by_entries_and_bytes(world: Any) -> None:
    cache = VisibilityCache(max_entries=2)
    first = visibility(world, [0.5, 0.5], cache=cache)
    visibility(world, [1.5, 0.5], cache=cache)
    visibility(world, [0.5, 0.5], cache=cache)  # touch: now the most recent
    visibility(world, [2.5, 0.5], cache=cache)  # evicts [1.5, 0.5]
    assert len(cache) == 2
    assert visibility(world, [0.5, 0.5], cache=cache) is first
    one = first.visible.nbytes + first.gamma.nbytes
    small = VisibilityCache(max_bytes=one + 1)
    visibility(world, [0.5, 0.5], cache=small)
    visibility(world, [1.5, 0.5], cache=small)
    assert len(small) == 1 and small.nbytes == one
    with pytest.raises(ValueError):
        VisibilityCache(max_entries=0)


def test_concurrent_requests_compute_once(world: Any) -> None:
    cache = VisibilityCache()
    calls = []
    result = visibility(world, [0.5, 0.5], cache=None)

    def slow() -> Visibility:
        calls.append(1)
        time.sleep(0.2)
        return result

    got: list[Visibility] = []
    threads = [
        threading.Thread(target=lambda: got.append(cache.get_or_compute("k", slow)))
        for _ in range(6)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(calls) == 1 and len(got) == 6 and all(g is result for g in got)


def test_a_failed_computation_is_not_cached_and_others_retry(world: Any) -> None:
    cache = VisibilityCache()

    def broken() -> Visibility:
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        cache.get_or_compute("k", broken)
    assert len(cache) == 0
    ok = visibility(world, [0.5, 0.5], cache=None)
    assert cache.get_or_compute("k", lambda: ok) is ok


@pytest.mark.parametrize("expected", [False, True])
def test_save_and_load_round_trip(world: Any, tmp_path: Path, expected: bool) -> None:
    if expected:
        vis = expected_visibility(world, [([2.5, 3.5], 1.0), ([12.5, 9.5], 3.0)], cache=None)
    else:
        vis = visibility(world, [2.5, 3.5], eye_height=2.5, exclusion_radius=4.0, cache=None)
    path = tmp_path / "vis.npz"
    save_visibility(vis, path)
    back = load_visibility(path)
    assert back.visible.dtype == vis.visible.dtype and back.gamma.dtype == vis.gamma.dtype
    np.testing.assert_array_equal(back.visible, vis.visible)
    np.testing.assert_array_equal(back.gamma, vis.gamma)
    for field in (
        "adversary", "adversaries", "weights", "eye_height", "target_height",
        "exclusion_radius", "group_names", "world_fingerprint",
    ):  # fmt: skip
        assert getattr(back, field) == getattr(vis, field), field
    assert load_visibility(path.read_bytes()).visible_fraction == vis.visible_fraction


def test_loading_something_else_says_what_is_wrong(tmp_path: Path) -> None:
    other = tmp_path / "other.npz"
    np.savez(other, labels=np.zeros(3))
    with pytest.raises(ValueError, match="not a Stealthnav visibility file"):
        load_visibility(other)
    with pytest.raises(ValueError, match="Cannot read the visibility file"):
        load_visibility(b"not a zip at all")
    single = tmp_path / "single.npy"
    np.save(single, np.zeros(3))
    with pytest.raises(ValueError, match="Cannot read the visibility file"):
        load_visibility(single)
