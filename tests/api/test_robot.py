"""On the robot, through the API: keep-out zones, the Nav2 bundle, paths out, path following,
a robot's recorded drives as IOC demonstrations and as a session's candidates."""

from __future__ import annotations

import io
import json
import math
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.planning.search import path_length
from backend.robot import read_trajectories
from backend.world import World
from backend.world.formats.map_server import read_map_zip
from tests.robot.bagfiles import pose_records, poses_along, write_bag

ODOM = "nav_msgs/msg/Odometry"


def _neutral(world: World) -> dict[str, float]:
    return {g: 0.0 for g in world.group_names}


def _plan(client: TestClient, body: dict[str, Any]) -> dict[str, Any]:
    r = client.post("/api/plan", json=body)
    assert r.status_code == 200, r.text
    return dict(r.json())


def _square(centre: list[float], half: float) -> list[list[float]]:
    x, y = centre
    return [[x - half, y - half], [x + half, y - half], [x + half, y + half], [x - half, y + half]]


def _in_square(points: np.ndarray, centre: list[float], half: float) -> np.ndarray:
    """Brute force, for an axis-aligned square: inside when within ``half`` on both axes."""
    d = np.abs(np.asarray(points, np.float64) - np.asarray(centre, np.float64))
    return np.asarray((d[:, 0] < half) & (d[:, 1] < half))


@pytest.fixture(scope="module")
def free_path(
    client: TestClient, scene_id: str, world: World, mission: dict[str, list[float]]
) -> dict[str, Any]:
    """The mission's plan on neutral weights, with no zone: what a zone then has to divert."""
    return _plan(
        client,
        {
            "scene_id": scene_id,
            "start": mission["start"],
            "goal": mission["goal"],
            "traversability": {"weights": _neutral(world)},
        },
    )


@pytest.fixture(scope="module")
def zone_centre(free_path: dict[str, Any]) -> list[float]:
    """A point halfway along the free path: a zone around it stands in the path's way."""
    path = free_path["path"]
    return list(path[len(path) // 2])


def _zoned_costmap(
    client: TestClient, scene_id: str, world: World, centre: list[float], half: float = 4.25
) -> dict[str, Any]:
    r = client.post(
        "/api/costmaps",
        json={
            "scene_id": scene_id,
            "traversability": {"weights": _neutral(world)},
            "keepout": [{"name": "nesting birds", "polygon": _square(centre, half)}],
        },
    )
    assert r.status_code == 201, r.text
    return dict(r.json())


# ---------------------------------------------------------------------- keep-out zones
def test_a_plan_goes_around_a_keepout_zone_with_its_footprint(
    client: TestClient,
    scene_id: str,
    world: World,
    mission: dict[str, list[float]],
    free_path: dict[str, Any],
    zone_centre: list[float],
) -> None:
    half = 4.25
    assert _in_square(np.array(free_path["path"]), zone_centre, half).any()
    cm = _zoned_costmap(client, scene_id, world, zone_centre, half)
    assert cm["keepout"] == [
        {"name": "nesting birds", "polygon": _square(zone_centre, half), "holes": []}
    ]
    assert cm["nav2_zip"] == f"/api/costmaps/{cm['id']}/nav2.zip"
    # the cells whose centre is inside the square, found here by brute force
    centres = world.grid.cells_to_points(np.argwhere(np.ones(world.shape, bool)))
    inside = _in_square(centres, zone_centre, half).reshape(world.shape)
    assert cm["stats"]["keepout_cells"] == int(inside.sum()) > 0
    values = np.load(io.BytesIO(client.get(f"/api/costmaps/{cm['id']}.npy").content))
    assert (values[inside] == 254).all()

    plan = _plan(
        client,
        {"scene_id": scene_id, "start": mission["start"], "goal": mission["goal"],
         "costmap_id": cm["id"]},
    )  # fmt: skip
    path = np.array(plan["path"])
    assert not _in_square(path, zone_centre, half).any()
    zone_cells = centres[inside.reshape(-1)]
    nearest = np.min(np.hypot(*(path[:, None, :] - zone_cells[None, :, :]).transpose(2, 0, 1)))
    assert nearest > 0.69  # the Warthog's inscribed radius: its footprint stays off too
    assert plan["length_m"] > free_path["length_m"]


def test_a_start_inside_a_zone_is_a_400_naming_it_also_after_a_restart(
    client: TestClient,
    scene_id: str,
    world: World,
    mission: dict[str, Any],
    zone_centre: list[float],
) -> None:
    cm = _zoned_costmap(client, scene_id, world, zone_centre)
    body = {"scene_id": scene_id, "start": zone_centre, "goal": mission["goal"],
            "costmap_id": cm["id"]}  # fmt: skip
    r = client.post("/api/plan", json=body)
    assert r.status_code == 400
    assert "keep-out zone 'nesting birds'" in r.json()["detail"]
    # A restart: the costmap comes back from its cached values, then from its recipe alone.
    runtime = client.app.state.runtime  # type: ignore[attr-defined]
    first = client.get(f"/api/costmaps/{cm['id']}.npy").content
    runtime.clear_caches()
    r = client.post("/api/plan", json=body)
    assert r.status_code == 400 and "'nesting birds'" in r.json()["detail"]
    runtime.data.costmap_file(cm["id"]).unlink()
    runtime.clear_caches()
    r = client.post("/api/plan", json=body)
    assert r.status_code == 400 and "'nesting birds'" in r.json()["detail"]
    assert client.get(f"/api/costmaps/{cm['id']}.npy").content == first
    assert client.get(f"/api/costmaps/{cm['id']}").json()["keepout"] == cm["keepout"]


def test_a_zone_restored_from_cached_values_is_seen_by_path_following(
    client: TestClient, scene_id: str, world: World, mission: dict[str, Any], zone_centre: list[float],
    free_path: dict[str, Any],
) -> None:  # fmt: skip
    from backend.services.costmaps import get_costmap_row, load_costmap

    cm = _zoned_costmap(client, scene_id, world, zone_centre)
    runtime = client.app.state.runtime  # type: ignore[attr-defined]
    runtime.clear_caches()
    with runtime.session_factory() as db:
        costmap = load_costmap(db, get_costmap_row(db, cm["id"]))
    from backend.planning import simulate_execution

    # the free path runs through the zone: its follower enters it, by name
    report = simulate_execution(costmap, free_path["path"])
    assert report.keepout_entries >= 1 and report.zones_entered == ("nesting birds",)


@pytest.mark.parametrize(
    ("zone", "words"),
    [
        ({"name": "bow tie", "polygon": [[10, 10], [20, 20], [20, 10], [10, 20]]}, "'bow tie'"),
        ({"name": "sliver", "polygon": [[10, 10], [20, 20], [10, 10]]}, "at least 3"),
        ({"name": "pond", "polygon": [[10, 10], [30, 10], [20, 30]],
          "holes": [[[40, 40], [45, 40], [42, 45]]]}, "outside the zone's outline"),
    ],
)  # fmt: skip
def test_a_zone_that_is_no_simple_polygon_is_a_400_sentence(
    client: TestClient, scene_id: str, world: World, zone: dict[str, Any], words: str
) -> None:
    r = client.post(
        "/api/costmaps",
        json={"scene_id": scene_id, "traversability": {"weights": _neutral(world)},
              "keepout": [zone]},
    )  # fmt: skip
    assert r.status_code == 400, r.text
    assert words in r.json()["detail"] and r.json()["detail"].endswith(".")


def test_a_zone_of_two_vertices_or_an_unknown_field_is_a_422(
    client: TestClient, scene_id: str, world: World
) -> None:
    base = {"scene_id": scene_id, "traversability": {"weights": _neutral(world)}}
    r = client.post("/api/costmaps", json={**base, "keepout": [{"polygon": [[1, 1], [2, 2]]}]})
    assert r.status_code == 422
    r = client.post("/api/costmaps", json={**base, "keepout": [{"polygon": [[1, 1], [2, 2], [1, "x"]]}]})  # fmt: skip
    assert r.status_code == 422


# ---------------------------------------------------------------------- the Nav2 bundle
def test_the_nav2_bundle_of_a_costmap_with_a_zone(
    client: TestClient, scene_id: str, world: World, zone_centre: list[float]
) -> None:
    cm = _zoned_costmap(client, scene_id, world, zone_centre)
    r = client.get(f"/api/costmaps/{cm['id']}/nav2.zip")
    assert r.status_code == 200 and r.headers["content-type"] == "application/zip"
    assert f"costmap-{cm['id']}-nav2.zip" in r.headers["content-disposition"]
    zf = zipfile.ZipFile(io.BytesIO(r.content))
    assert {"keepout_mask.yaml", "keepout_mask.pgm", "costmap_filter_params.yaml",
            "nav2_costmap_params.yaml", "keepout_filter.launch.py", "README.md"} <= set(zf.namelist())  # fmt: skip
    mask = read_map_zip(r.content, "keepout_mask.yaml")
    assert mask.mode == "raw" and mask.origin == (*world.origin, 0.0)
    values = np.load(io.BytesIO(client.get(f"/api/costmaps/{cm['id']}.npy").content))
    assert mask.values.shape == values.shape
    assert (mask.values[values == 254] == 100).all()  # zones and obstacles: keep out
    assert (mask.values[values == 0] == 0).all()
    info = yaml.safe_load(zf.read("costmap_filter_params.yaml"))
    params = info["costmap_filter_info_server"]["ros__parameters"]
    assert (params["type"], params["base"], params["multiplier"]) == (0, 0.0, 1.0)
    assert params["filter_info_topic"] == "/costmap_filter_info"
    assert params["mask_topic"] == "/keepout_filter_mask"
    assert client.get("/api/costmaps/nope/nav2.zip").status_code == 404


# ---------------------------------------------------------------------- paths out, path following
@pytest.mark.parametrize("fmt", ["geojson", "csv", "mcap"])
def test_a_missions_path_downloads_and_reads_back_to_the_same_points(
    client: TestClient, free_path: dict[str, Any], world: World, fmt: str
) -> None:
    r = client.get(f"/api/missions/{free_path['mission_id']}/path.{fmt}")
    assert r.status_code == 200
    assert f'mission-{free_path["mission_id"]}.{fmt}"' in r.headers["content-disposition"]
    (back,) = read_trajectories(r.content, world.grid, filename=f"path.{fmt}")
    np.testing.assert_allclose(back.points, free_path["path"])
    if fmt == "geojson":
        assert json.loads(r.content)["geometry"]["type"] == "LineString"
    assert client.get(f"/api/missions/nope/path.{fmt}").status_code == 404


def test_simulate_reports_how_the_robot_followed_the_path(
    client: TestClient,
    scene_id: str,
    world: World,
    mission: dict[str, Any],
    zone_centre: list[float],
) -> None:
    body = {
        "scene_id": scene_id, "start": mission["start"], "goal": mission["goal"],
        "traversability": {"weights": _neutral(world)},
        "keepout": [{"name": "nesting birds", "polygon": _square(zone_centre, 4.25)}],
    }  # fmt: skip
    assert _plan(client, body)["execution"] is None
    # Inflated well beyond the default (1.1 m, above the footprint's 0.69 m half-width): here
    # the robot keeps off the zone.
    roomy = {"inscribed_radius": 1.1, "inflation_radius": 3.0, "cost_scaling_factor": 3.0}
    plan = _plan(client, {**body, "inflation": roomy, "simulate": True})
    run = plan["execution"]
    assert run["completed"] is True and run["outcome"] == "reached the goal"
    assert run["keepout_entries"] == 0 and run["zones_entered"] == []
    assert run["min_clearance_m"] > 0 and run["first_contact"] is None
    assert run["time_s"] > 0 and run["path_length_m"] == pytest.approx(plan["length_m"], abs=1e-3)
    end = np.array(run["track"][-1])
    assert np.hypot(*(end - np.array(plan["path"][-1]))) <= 0.5  # the goal tolerance
    # Not inflated at all: the plan brushes the zone's cells and the footprint enters them.
    bare = {"inscribed_radius": 0.0, "inflation_radius": 0.0, "cost_scaling_factor": 3.0}
    brushed = _plan(client, {**body, "inflation": bare, "simulate": True})["execution"]
    assert brushed["keepout_entries"] >= 1 and brushed["zones_entered"] == ["nesting birds"]
    assert brushed["min_clearance_m"] == 0 and brushed["first_contact"] is not None
    # A stored costmap's plan is checked the same way.
    again = _plan(client, {"scene_id": scene_id, "start": mission["start"], "goal": mission["goal"],
                           "costmap_id": plan["costmap_id"], "simulate": True})  # fmt: skip
    assert again["execution"] == run


# ---------------------------------------------------------------------- recorded drives
def _upload(client: TestClient, scene_id: str, name: str, data: bytes, **form: Any) -> Any:
    return client.post(
        f"/api/scenes/{scene_id}/trajectories",
        files={"file": (name, data)},
        data={k: str(v) for k, v in form.items()},
    )


def _bag_bytes(tmp_path: Path, kind: str, records: list[Any]) -> tuple[str, bytes]:
    """(file name, bytes) of a bag of ``kind`` as it would be uploaded: a ROS 1 .bag, an .mcap,
    or a zip of a ROS 2 bag folder."""
    bag = write_bag(tmp_path / f"drive-{kind}", kind, records)
    if kind == "ros1":
        return "drive.bag", bag.read_bytes()
    if kind == "mcap":
        (storage,) = bag.glob("*.mcap")
        return "drive.mcap", storage.read_bytes()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for f in bag.iterdir():
            zf.write(f, f"drive/{f.name}")
    return "drive.zip", buf.getvalue()


@pytest.mark.parametrize("kind", ["ros1", "mcap", "db3"])
def test_a_bag_of_odometry_comes_back_on_the_scenes_cells(
    client: TestClient, scene_id: str, world: World, free_path: dict[str, Any], tmp_path: Path,
    kind: str,
) -> None:  # fmt: skip
    poses = poses_along(free_path["path"])
    name, data = _bag_bytes(tmp_path, kind, pose_records(kind, "/odom", ODOM, poses))
    r = _upload(client, scene_id, name, data)
    assert r.status_code == 201, r.text
    (t,) = r.json()["trajectories"]
    assert (t["topic"], t["msgtype"], t["frame"], t["n_poses"]) == ("/odom", "nav_msgs/Odometry", "map", len(poses))  # fmt: skip
    expected = world.grid.points_to_cells(np.array([[p.x, p.y] for p in poses]))
    got = world.grid.points_to_cells(np.array(t["points"]))
    # every logged cell is on the chain, in order, and the chain is 8-connected
    assert [tuple(c) for c in got[[0, -1]]] == [tuple(expected[0]), tuple(expected[-1])]
    assert {tuple(c) for c in expected} <= {tuple(c) for c in got}
    assert np.abs(np.diff(got, axis=0)).max() == 1
    assert t["duration_s"] == pytest.approx((poses[-1].t_ns - poses[0].t_ns) / 1e9, abs=1e-3)


def test_a_bag_with_two_pose_topics_asks_for_one_and_reads_the_one_named(
    client: TestClient, scene_id: str, free_path: dict[str, Any], tmp_path: Path
) -> None:
    poses = poses_along(free_path["path"])
    records = pose_records("ros1", "/odom", ODOM, poses) + pose_records(
        "ros1", "/amcl_pose", "geometry_msgs/msg/PoseWithCovarianceStamped", poses[::5]
    )
    name, data = _bag_bytes(tmp_path, "ros1", records)
    r = _upload(client, scene_id, name, data)
    assert r.status_code == 400
    assert "/odom" in r.json()["detail"] and "/amcl_pose" in r.json()["detail"]
    r = _upload(client, scene_id, name, data, topic="/amcl_pose")
    assert r.status_code == 201 and r.json()["trajectories"][0]["n_poses"] == len(poses[::5])
    r = _upload(client, scene_id, name, data, topic="/cmd_vel")
    assert r.status_code == 400 and "/cmd_vel" in r.json()["detail"]


def test_poses_in_the_odom_frame_need_the_frames_offset(
    client: TestClient, scene_id: str, free_path: dict[str, Any], tmp_path: Path
) -> None:
    # The robot logged in 'odom', which sits at (5, -3) in the map, turned by 30 degrees.
    ox, oy, yaw = 5.0, -3.0, math.radians(30)
    c, s = math.cos(-yaw), math.sin(-yaw)
    in_odom = [[c * (x - ox) - s * (y - oy), s * (x - ox) + c * (y - oy)] for x, y in free_path["path"]]  # fmt: skip
    poses = poses_along(in_odom, frame="odom")
    name, data = _bag_bytes(tmp_path, "mcap", pose_records("mcap", "/odom", ODOM, poses))
    r = _upload(client, scene_id, name, data)
    assert r.status_code == 400 and "'odom'" in r.json()["detail"]
    r = _upload(client, scene_id, name, data, offset_x=ox, offset_y=oy, offset_yaw=yaw)
    assert r.status_code == 201, r.text
    (t,) = r.json()["trajectories"]
    assert t["frame"] == "odom"
    np.testing.assert_allclose(t["points"][0], free_path["path"][0], atol=1e-6)
    np.testing.assert_allclose(t["points"][-1], free_path["path"][-1], atol=1e-6)


def test_csv_and_geojson_drives_and_thirty_second_cuts(
    client: TestClient, scene_id: str, free_path: dict[str, Any]
) -> None:
    poses = poses_along(free_path["path"], hz=2.0)
    t0 = poses[0].t_ns
    csv = "t,x,y\n" + "".join(f"{(p.t_ns - t0) / 1e9},{p.x},{p.y}\n" for p in poses)
    r = _upload(client, scene_id, "drive.csv", csv.encode())
    assert r.status_code == 201 and len(r.json()["trajectories"]) == 1
    whole = r.json()["trajectories"][0]
    r = _upload(client, scene_id, "drive.csv", csv.encode(), drive_seconds=30)
    assert r.status_code == 201
    drives = r.json()["trajectories"]
    duration = (poses[-1].t_ns - t0) / 1e9
    assert len(drives) == math.ceil(duration / 30) > 1
    assert all(d["duration_s"] <= 30 + 1e-6 for d in drives)
    # consecutive drives meet: the first starts where the whole does, the last ends there too
    assert drives[0]["points"][0] == whole["points"][0]
    assert drives[-1]["points"][-1] == whole["points"][-1]
    line = {"type": "Feature", "properties": {"name": "patrol"},
            "geometry": {"type": "LineString", "coordinates": free_path["path"]}}  # fmt: skip
    r = _upload(client, scene_id, "patrol.geojson", json.dumps(line).encode())
    assert r.status_code == 201 and r.json()["trajectories"][0]["topic"] == "patrol"
    # without stamps there is nothing to cut by
    r = _upload(client, scene_id, "patrol.geojson", json.dumps(line).encode(), drive_seconds=30)
    assert r.status_code == 400 and "time stamps" in r.json()["detail"]


@pytest.mark.parametrize(
    ("name", "data", "words"),
    [
        ("drive.bag", b"", "is empty"),
        ("drive.bag", b"not a bag at all", "is not a ROS 1 bag"),
        ("drive.csv", b"a,b\n1,2\n", "no 'x' and 'y' columns"),
        ("drive.csv", b"x,y\n1e6,1e6\n1e6,2e6\n", "leaves the map"),
        ("notes.pdf", b"%PDF-1.7\x00\x01", "is not a recording this reads"),
    ],
)
def test_a_file_that_is_no_usable_recording_is_a_400_sentence(
    client: TestClient, scene_id: str, name: str, data: bytes, words: str
) -> None:
    r = _upload(client, scene_id, name, data)
    assert r.status_code == 400, r.text
    assert words in r.json()["detail"]


def test_recordings_over_the_upload_limit_and_on_unknown_scenes(
    client: TestClient, tmp_path: Path, make_settings: Callable[..., Any]
) -> None:
    assert _upload(client, "nope", "d.csv", b"x,y\n0.5,0.5\n3.5,0.5\n").status_code == 404
    with TestClient(create_app(make_settings(tmp_path, None, max_upload_bytes=1000))) as small:
        sid = small.get("/api/scenes").json()[0]["id"]
        body = b"x,y\n" + b"0.5,0.5\n3.5,0.5\n" * 100
        r = _upload(small, sid, "d.csv", body)
        assert r.status_code == 413 and "crop the recording" in r.json()["detail"]


def test_imported_drives_are_ioc_demonstrations(
    client: TestClient, scene_id: str, mission: dict[str, Any], free_path: dict[str, Any],
    tmp_path: Path,
) -> None:  # fmt: skip
    poses = poses_along(free_path["path"])
    name, data = _bag_bytes(tmp_path, "ros1", pose_records("ros1", "/odom", ODOM, poses))
    drives = _upload(client, scene_id, name, data, drive_seconds=30).json()["trajectories"]
    r = client.post(
        "/api/ioc",
        json={"scene_id": scene_id, "mode": "traversability",
              "demonstrations": [d["points"] for d in drives]},
    )  # fmt: skip
    assert r.status_code == 201, r.text
    fit = r.json()
    # the fit's weights make a costmap to plan on
    plan = _plan(client, {"scene_id": scene_id, "start": mission["start"], "goal": mission["goal"],
                          "traversability": {"ioc_id": fit["id"]}})  # fmt: skip
    assert plan["failure"] is None


# ---------------------------------------------------------------------- a session's candidates
def test_given_trajectories_join_a_sessions_candidates_and_are_shown(
    client: TestClient, scene_id: str, mission: dict[str, Any], free_path: dict[str, Any],
    world: World, admin: dict[str, str], label: Any,
) -> None:  # fmt: skip
    drove = poses_along(free_path["path"])
    driven = [[p.x, p.y] for p in drove]
    body = {"scene_id": scene_id, "annotator": "robot", "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"], "n_candidates": 4, "seed": 2,
            "trajectories": [driven], "features": "thesis"}  # fmt: skip
    r = client.post("/api/sessions", json=body)
    assert r.status_code == 201, r.text
    s = r.json()
    assert s["n_candidates"] == 5 and s["requested"] == 4
    export = client.get(f"/api/sessions/{s['id']}/export", headers=admin).json()
    given = export["candidates"][-1]
    cells = world.grid.points_to_cells(np.array(given["points"]))
    assert {tuple(c) for c in world.grid.points_to_cells(np.array(driven))} <= {
        tuple(c) for c in cells
    }
    assert np.abs(np.diff(cells, axis=0)).max() == 1
    assert sum(given["features"].values()) == pytest.approx(1.0)  # mean shares of the groups
    # With metres features, the same drive's features are its metres on each group.
    metres = client.post("/api/sessions", json={**body, "features": "metres"}).json()
    export_m = client.get(f"/api/sessions/{metres['id']}/export", headers=admin).json()
    given_m = export_m["candidates"][-1]
    assert given_m["points"] == given["points"]
    assert list(given_m["features"]) == metres["feature_names"]
    assert sum(given_m["features"].values()) == pytest.approx(path_length(cells, world.resolution))
    # it is shown to the annotator like any other candidate
    shown: set[str] = set()
    for _ in range(10):
        q = client.get(f"/api/sessions/{s['id']}/query").json()
        shown |= {q["a"]["trajectory_id"], q["b"]["trajectory_id"]}
        if given["trajectory_id"] in shown:
            break
        label(client, s, ["a"])
    assert given["trajectory_id"] in shown


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda t, m: [[-50.0, -50.0], *t], "leaves the map"),
        (lambda t, m: t[len(t) // 2 :], "from the start"),
        (lambda t, m: t[: len(t) // 2], "from the goal"),
    ],
)
def test_a_given_trajectory_that_is_no_candidate_is_a_400_naming_it(
    client: TestClient, scene_id: str, mission: dict[str, Any], free_path: dict[str, Any],
    change: Callable[[list[Any], dict[str, Any]], list[Any]], words: str,
) -> None:  # fmt: skip
    body = {"scene_id": scene_id, "annotator": "robot", "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"], "n_candidates": 3,
            "trajectories": [free_path["path"], change(free_path["path"], mission)]}  # fmt: skip
    r = client.post("/api/sessions", json=body)
    assert r.status_code == 400, r.text
    assert "'trajectories' item 2" in r.json()["detail"] and words in r.json()["detail"]


def test_a_given_trajectory_through_an_obstacle_is_a_400(
    client: TestClient, scene_id: str, mission: dict[str, Any], obstacle_point: list[float]
) -> None:
    body = {"scene_id": scene_id, "annotator": "robot", "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"], "n_candidates": 2,
            "trajectories": [[mission["start"], obstacle_point, mission["goal"]]]}  # fmt: skip
    r = client.post("/api/sessions", json=body)
    assert r.status_code == 400, r.text
    assert "'trajectories' item 1 crosses an obstacle" in r.json()["detail"]


def test_more_candidates_than_a_session_takes_is_a_422(
    client: TestClient, scene_id: str, mission: dict[str, Any], free_path: dict[str, Any]
) -> None:
    from backend.services.sessions import MAX_CANDIDATES

    body = {"scene_id": scene_id, "annotator": "robot", "mode": "traversability",
            "start": mission["start"], "goal": mission["goal"], "n_candidates": MAX_CANDIDATES,
            "trajectories": [free_path["path"]]}  # fmt: skip
    r = client.post("/api/sessions", json=body)
    assert r.status_code == 422 and f"at most {MAX_CANDIDATES}" in r.text
