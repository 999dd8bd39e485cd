"""Costmaps (build, PNG/NPY/ROS exports, rebuild), missions (plan) and IOC fits."""

from __future__ import annotations

import io
import zipfile
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.planning import build_costmap
from backend.world import World
from backend.world.formats import npz_bytes


def _weights(world: World, **given: float) -> dict[str, float]:
    return {g: given.get(g, 0.0) for g in world.group_names}


def _costmap(client: TestClient, body: dict[str, Any]) -> dict[str, Any]:
    r = client.post("/api/costmaps", json=body)
    assert r.status_code == 201, r.text
    return dict(r.json())


def test_a_costmap_from_given_weights_and_its_files(
    client: TestClient, scene_id: str, world: World
) -> None:
    body = {
        "scene_id": scene_id,
        "traversability": {"weights": _weights(world, road=1.0, grass=0.5)},
    }
    cm = _costmap(client, body)
    assert (cm["width"], cm["height"]) == (64, 64)
    assert cm["context"] == {"traversability": 1.0, "concealment": 0.0}
    assert cm["stats"]["lethal"] == int(world.lethal_mask.sum())
    npy = client.get(f"/api/costmaps/{cm['id']}.npy")
    assert npy.status_code == 200
    values = np.load(io.BytesIO(npy.content))
    assert values.shape == (64, 64) and values.dtype == np.uint8
    assert (values[world.lethal_mask] == 254).all()
    png = client.get(f"/api/costmaps/{cm['id']}.png")
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
    z = client.get(f"/api/costmaps/{cm['id']}/ros.zip")
    assert z.status_code == 200
    names = zipfile.ZipFile(io.BytesIO(z.content)).namelist()
    assert any(n.endswith(".yaml") for n in names) and any(n.endswith(".pgm") for n in names)
    assert client.get(f"/api/costmaps/{cm['id']}").json()["id"] == cm["id"]


def test_a_costmap_is_rebuilt_when_its_cached_file_is_gone(
    client: TestClient, scene_id: str, world: World
) -> None:
    cm = _costmap(
        client,
        {
            "scene_id": scene_id,
            "traversability": {"weights": _weights(world, water=-1.0, road=1.0)},
        },
    )
    first = client.get(f"/api/costmaps/{cm['id']}.npy").content
    runtime = client.app.state.runtime  # type: ignore[attr-defined]
    runtime.data.costmap_file(cm["id"]).unlink()
    runtime.clear_caches()
    again = client.get(f"/api/costmaps/{cm['id']}.npy").content
    assert np.array_equal(np.load(io.BytesIO(first)), np.load(io.BytesIO(again)))
    assert runtime.data.costmap_file(cm["id"]).exists()


@pytest.mark.parametrize("features", ["thesis", "metres"])
def test_a_costmap_from_a_labelling_session(
    client: TestClient,
    scene_id: str,
    make_session: Callable[..., dict[str, Any]],
    mission: dict[str, Any],
    world: World,
    features: str,
) -> None:
    s = make_session(features=features)
    q = client.get(f"/api/sessions/{s['id']}/query").json()
    client.post(f"/api/sessions/{s['id']}/answers", json={"query_id": q["query_id"], "choice": "a"},
                headers={"X-Session-Token": s["token"]})  # fmt: skip
    cm = _costmap(client, {"scene_id": scene_id, "traversability": {"session_id": s["id"]}})
    w = client.get(f"/api/sessions/{s['id']}/weights").json()
    assert cm["stats"]["weights"]["traversability"] == pytest.approx(w["costmap_weights"])
    assert cm["stats"]["features"]["traversability"] == features
    if features == "thesis":
        assert w["costmap_weights"] == pytest.approx(w["mean"])  # the thesis plans with the mean
    # The session's weights make the costmap the core makes of them, for their kind of features.
    want = build_costmap(
        world,
        traversability=np.array([w["costmap_weights"][n] for n in s["feature_names"]]),
        features=features,
    )
    got = np.load(io.BytesIO(client.get(f"/api/costmaps/{cm['id']}.npy").content))
    assert np.array_equal(got, want.values)
    # ... also when rebuilt from the stored recipe.
    runtime = client.app.state.runtime  # type: ignore[attr-defined]
    runtime.data.costmap_file(cm["id"]).unlink()
    runtime.clear_caches()
    again = np.load(io.BytesIO(client.get(f"/api/costmaps/{cm['id']}.npy").content))
    assert np.array_equal(again, want.values)
    r = client.post("/api/costmaps", json={"scene_id": scene_id, "concealment": {"session_id": s["id"]},
                                           "adversary": mission["adversary"]})  # fmt: skip
    assert r.status_code == 400 and "traversability" in r.json()["detail"]


def test_a_balanced_costmap_with_an_adversary(
    client: TestClient, scene_id: str, world: World, mission: dict[str, Any]
) -> None:
    body = {
        "scene_id": scene_id,
        "traversability": {"weights": _weights(world, road=1.0)},
        "concealment": {"weights": _weights(world, tree_bush=1.0)},
        "adversary": mission["adversary"],
        "context": {"traversability": 0.5, "concealment": 0.5},
        "inflation": {"inscribed_radius": 0.5, "inflation_radius": 2.0, "cost_scaling_factor": 2.0},
    }
    cm = _costmap(client, body)
    assert cm["context"] == {"traversability": 0.5, "concealment": 0.5}


@pytest.mark.parametrize(
    ("change", "status", "word"),
    [
        (
            {"concealment": None, "context": {"traversability": 0.5, "concealment": 0.5}},
            400,
            "concealment",
        ),
        ({"adversary": None}, 400, "adversary"),
        ({"adversary": [999.0, 1.0]}, 400, "off the map"),
        ({"traversability": {"weights": {"lava": 1.0}}}, 400, "lava"),
        ({"traversability": {"session_id": "nope"}}, 404, "nope"),
        ({"traversability": {"ioc_id": "nope"}}, 404, "nope"),
        ({"traversability": {}}, 422, None),
        ({"traversability": {"session_id": "x", "weights": {}}}, 422, None),
        ({"context": {"traversability": 2.0, "concealment": 0.0}}, 422, None),
        (
            {"inflation": {"inscribed_radius": 3.0, "inflation_radius": 1.0}},
            400,
            "inflation radius",
        ),
    ],
)
def test_costmap_refusals(
    client: TestClient, scene_id: str, world: World, mission: dict[str, Any],
    change: dict[str, Any], status: int, word: str | None,
) -> None:  # fmt: skip
    body: dict[str, Any] = {
        "scene_id": scene_id,
        "traversability": {"weights": _weights(world, road=1.0)},
        "concealment": {"weights": _weights(world, tree_bush=1.0)},
        "adversary": mission["adversary"],
    }
    body.update(change)
    body = {k: v for k, v in body.items() if v is not None}
    r = client.post("/api/costmaps", json=body)
    assert r.status_code == status, r.text
    if word:
        assert word in r.json()["detail"]


def test_unknown_costmap_is_a_404(client: TestClient) -> None:
    for suffix in (".png", ".npy", "/ros.zip", ""):
        r = client.get(f"/api/costmaps/nope{suffix}")
        assert r.status_code == 404 and "nope" in r.json()["detail"]
    r = client.post("/api/costmaps", json={"scene_id": "nope"})
    assert r.status_code == 404


# ---------------------------------------------------------------------- plan
def test_plan_on_a_stored_costmap(
    client: TestClient, scene_id: str, world: World, mission: dict[str, Any]
) -> None:
    cm = _costmap(
        client, {"scene_id": scene_id, "traversability": {"weights": _weights(world, road=1.0)}}
    )
    r = client.post("/api/plan", json={"scene_id": scene_id, "start": mission["start"],
                                       "goal": mission["goal"], "costmap_id": cm["id"]})  # fmt: skip
    assert r.status_code == 200, r.text
    p = r.json()
    assert set(p) >= {"path", "length_m", "unconcealed_fraction", "cost", "failure", "planning_ms"}
    assert p["path"][0] == pytest.approx(mission["start"]) and p["path"][-1] == pytest.approx(
        mission["goal"]
    )
    assert p["unconcealed_fraction"] is None and p["failure"] is None
    straight = float(np.hypot(*np.subtract(mission["goal"], mission["start"])))
    assert p["length_m"] >= straight - 1e-6 and p["planning_ms"] >= 0
    cells = world.grid.points_to_cells(np.array(p["path"]))
    assert not world.lethal_mask[cells[:, 0], cells[:, 1]].any()


def test_plan_inline_measures_against_the_adversary(
    client: TestClient, scene_id: str, world: World, mission: dict[str, Any]
) -> None:
    from backend.sight import visibility

    body = {"scene_id": scene_id, "start": mission["start"], "goal": mission["goal"],
            "concealment": {"weights": _weights(world, tree_bush=1.0, building_sidewalk_wall_fence=1.0)},
            "adversary": mission["adversary"]}  # fmt: skip
    r = client.post("/api/plan", json=body)
    assert r.status_code == 200, r.text
    p = r.json()
    vis = visibility(world, mission["adversary"]).visible
    cells = world.grid.points_to_cells(np.array(p["path"]))
    seen = vis[cells[:, 0], cells[:, 1]].mean()
    assert 0.0 <= p["unconcealed_fraction"] <= 1.0
    assert p["unconcealed_fraction"] == pytest.approx(seen, abs=0.2)


def test_plan_refusals_name_why(
    client: TestClient, scene_id: str, world: World, mission: dict[str, Any], obstacle_point: list[float],
    make_flat_world: Callable[..., World],
) -> None:  # fmt: skip
    layer = {"traversability": {"weights": _weights(world, road=1.0)}}
    r = client.post(
        "/api/plan",
        json={"scene_id": scene_id, "start": obstacle_point, "goal": mission["goal"], **layer},
    )
    assert (
        r.status_code == 400 and "start" in r.json()["detail"] and "obstacle" in r.json()["detail"]
    )
    r = client.post(
        "/api/plan",
        json={"scene_id": scene_id, "start": mission["start"], "goal": [1e4, 1.0], **layer},
    )
    assert (
        r.status_code == 400
        and "goal" in r.json()["detail"]
        and "off the map" in r.json()["detail"]
    )
    r = client.post("/api/plan", json={"scene_id": scene_id, "start": mission["start"], "goal": mission["goal"],
                                       "costmap_id": "nope"})  # fmt: skip
    assert r.status_code == 404
    # A goal walled in by buildings: unreachable.
    wall = [
        (r_, c_) for r_ in range(4, 11) for c_ in range(4, 11) if r_ in (4, 10) or c_ in (4, 10)
    ]
    boxed = make_flat_world(14, 14, cells={"building": wall}, name="walled")
    up = client.post("/api/scenes/upload", files={"file": ("walled.npz", npz_bytes(boxed))})
    assert up.status_code == 201, up.text
    bid = up.json()["id"]
    inside = list(boxed.grid.cell_to_world(7, 7))
    outside = list(boxed.grid.cell_to_world(1, 1))
    grass = {g: (1.0 if g == "grass" else 0.0) for g in boxed.group_names}
    r = client.post("/api/plan", json={"scene_id": bid, "start": outside, "goal": inside,
                                       "traversability": {"weights": grass},
                                       "inflation": {"inscribed_radius": 0.0, "inflation_radius": 0.0}})  # fmt: skip
    assert r.status_code == 400
    assert "unreachable" in r.json()["detail"]
    other = _costmap(client, {"scene_id": bid, "traversability": {"weights": grass}})
    r = client.post("/api/plan", json={"scene_id": scene_id, "start": mission["start"], "goal": mission["goal"],
                                       "costmap_id": other["id"]})  # fmt: skip
    assert r.status_code == 400 and bid in r.json()["detail"]


# ---------------------------------------------------------------------- ioc
def test_ioc_fit_from_a_demonstration_and_as_a_costmap_layer(
    client: TestClient, make_flat_world: Callable[..., World]
) -> None:
    # Grass on top, sand below; the demonstration leaves the sand for the grass and comes
    # back, a detour that only a preference for grass explains.
    w = make_flat_world(
        10, 16, cells={"sand": [(r, c) for r in range(5, 10) for c in range(16)]}, name="strip"
    )
    sid = client.post("/api/scenes/upload", files={"file": ("strip.npz", npz_bytes(w))}).json()[
        "id"
    ]
    cells = [(7, 1), (6, 2), (5, 3), (4, 4), (3, 5)] + [(3, c) for c in range(6, 10)]
    cells += [(4, 10), (5, 11), (6, 12), (7, 13)]
    demo = w.grid.cells_to_points(np.array(cells)).tolist()
    r = client.post(
        "/api/ioc", json={"scene_id": sid, "mode": "traversability", "demonstrations": [demo]}
    )
    assert r.status_code == 201, r.text
    fit = r.json()
    assert set(fit) >= {"id", "weights", "iterations", "log_likelihood"}
    assert fit["weights"]["grass"] > fit["weights"]["sand"]
    assert fit["log_likelihood"] <= 0 and fit["iterations"] >= 1
    assert client.get(f"/api/ioc/{fit['id']}").json() == fit
    cm = _costmap(client, {"scene_id": sid, "traversability": {"ioc_id": fit["id"]}})
    assert cm["stats"]["weights"]["traversability"] == pytest.approx(fit["weights"])
    r = client.post(
        "/api/ioc", json={"scene_id": sid, "mode": "concealment", "demonstrations": [demo]}
    )
    assert r.status_code == 400 and "adversary" in r.json()["detail"]
    r = client.post(
        "/api/ioc", json={"scene_id": sid, "mode": "traversability", "demonstrations": [[demo[0]]]}
    )
    assert r.status_code == 400
    r = client.post(
        "/api/ioc", json={"scene_id": sid, "mode": "traversability", "demonstrations": []}
    )
    assert r.status_code == 422
    assert client.get("/api/ioc/nope").status_code == 404
