"""A query's scene and its recording: what the annotator's 3D view holds."""

from __future__ import annotations

import json
import threading
import urllib.request

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.world import World
from viewer.live import MISSION_COLOR, start_live_viewer
from viewer.recording import RecordedMessage, RecordingCache, read_recording
from viewer.scene import (
    A_COLOR,
    B_COLOR,
    QueryScene,
    record_query_scene,
    resample_in_step,
    srgb_to_linear,
)
from viewer.terrain import SceneFrame

CLASSES = ("grass", "tree", "building")


def small_world() -> World:
    """16 x 12 cells of grass: trees in a row, one building, ground rising 0.5 m per column."""
    labels = np.zeros((12, 16), np.uint8)
    labels[5, 4:9] = 1
    labels[2, 12] = 2
    heights = np.array([0.0, 8.0, 10.0], np.float32)[labels]
    elevation = np.tile(np.arange(16, dtype=np.float32) * 0.5, (12, 1))
    return World(
        classes=CLASSES,
        labels=labels,
        elevation=elevation,
        object_height=heights,
        groups={"tree": ("tree",), "building": ("building",)},
        lethal=("building",),
    )


def make_query(world: World, *, adversary: tuple[float, float] | None = (8.5, 9.5)) -> QueryScene:
    a = np.array([[1.5, 1.5], [7.5, 1.5], [14.5, 10.5]])
    b = np.array([[1.5, 1.5], [1.5, 10.5], [14.5, 10.5]])
    return QueryScene(
        world=world, start=(1.5, 1.5), goal=(14.5, 10.5), a=a, b=b, adversary=adversary
    )


@pytest.fixture(scope="module")
def recorded() -> tuple[World, QueryScene, float, list[RecordedMessage]]:
    world = small_world()
    query = make_query(world)
    duration, messages = read_recording(record_query_scene(query, seconds=2.0, fps=5.0))
    return world, query, duration, messages


def glb_attribute(glb: bytes, attribute: str) -> np.ndarray:
    """The vertex attribute (``POSITION``, ``COLOR_0``...) of the first mesh of a GLB file."""
    json_len = int.from_bytes(glb[12:16], "little")
    doc = json.loads(glb[20 : 20 + json_len])
    binary = glb[20 + json_len + 8 :]
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"][attribute]]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {5121: np.uint8, 5125: np.uint32, 5126: np.float32}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    return np.frombuffer(binary, dtype, acc["count"] * width, start).reshape(acc["count"], width)


def terrain_glb(messages: list[RecordedMessage]) -> bytes:
    return bytes(by_name(messages, "GlbMessage")["/terrain"].body["props"]["glb_data"])


def by_name(messages: list[RecordedMessage], type_: str) -> dict[str, RecordedMessage]:
    return {m.name: m for m in messages if m.type == type_ and m.name is not None}


def test_the_recording_holds_the_terrain_mesh_one_vertex_per_cell_in_class_colours(
    recorded,
) -> None:
    world, _, _, messages = recorded
    vertices = glb_attribute(terrain_glb(messages), "POSITION")
    assert len(vertices) == 12 * 16
    colours = glb_attribute(terrain_glb(messages), "COLOR_0")[:, :3]
    # A grass cell keeps its map colour (linearised for the renderer); no vertex is black.
    assert colours.min(axis=1).max() > 0
    assert len(np.unique(colours, axis=0)) > 1
    # Smooth shading: one unit normal per vertex, all leaning west (the ground rises eastwards).
    normals = glb_attribute(terrain_glb(messages), "NORMAL")
    assert normals.shape == vertices.shape
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    assert np.all(normals[:, 0] < 0) and np.all(normals[:, 2] > 0)
    zs = vertices[:, 2]
    assert zs.min() == pytest.approx(0.0) and zs.max() == pytest.approx(7.5)


def test_tall_cells_stand_up_as_boxes_of_their_height(recorded) -> None:
    _, _, _, messages = recorded
    props = by_name(messages, "BatchedMeshesMessage")["/objects"].body["props"]
    scales = props["batched_scales"].reshape(-1, 3)
    assert sorted(scales[:, 2].tolist()) == [8.0] * 5 + [10.0]


def test_trajectory_a_is_blue_and_b_pink_riding_just_above_the_ground(recorded) -> None:
    world, query, _, messages = recorded
    lines = by_name(messages, "LineSegmentsMessage")
    assert set(lines) == {"/trajectories/a", "/trajectories/b"}
    assert lines["/trajectories/a"].body["props"]["colors"].tolist() == list(A_COLOR)
    assert lines["/trajectories/b"].body["props"]["colors"].tolist() == list(B_COLOR)
    frame = SceneFrame.of(world)
    for key, pts in (("a", query.a), ("b", query.b)):
        seg = lines[f"/trajectories/{key}"].body["props"]["points"].reshape(-1, 2, 3)
        assert len(seg) == len(pts) - 1
        # Segment ends are the trajectory's points, moved into the scene frame.
        assert np.allclose(seg[:, 0, :2], pts[:-1] - frame.centre)
        assert np.allclose(seg[-1, 1, :2], pts[-1] - frame.centre)
        ground = world.elevation[
            world.grid.points_to_cells(pts)[:, 0], world.grid.points_to_cells(pts)[:, 1]
        ]
        lift = seg[:, 0, 2] - ground[:-1]
        assert np.all(lift > 0) and np.all(lift < 2.0)


def test_start_goal_and_adversary_are_labelled_markers(recorded) -> None:
    world, query, _, messages = recorded
    spheres = by_name(messages, "IcosphereMessage")
    labels = by_name(messages, "LabelMessage")
    assert set(spheres) == {"/markers/start", "/markers/goal", "/markers/adversary"}
    assert {
        labels[f"/markers/{k}/label"].body["props"]["text"] for k in ("start", "goal", "adversary")
    } == {
        "start",
        "goal",
        "adversary",
    }
    positions = {
        m.name: m.body["position"]
        for m in messages
        if m.type == "SetPositionMessage" and m.time == 0.0
    }
    frame = SceneFrame.of(world)
    assert np.allclose(positions["/markers/goal"][:2], np.array(query.goal) - frame.centre)


def test_a_traversability_query_has_no_adversary_marker(make_flat_world) -> None:
    query = make_query(small_world(), adversary=None)
    _, messages = read_recording(record_query_scene(query, animate=False))
    assert "/markers/adversary" not in by_name(messages, "IcosphereMessage")
    assert "/markers/start" in by_name(messages, "IcosphereMessage")


def test_the_replay_drives_both_robots_in_step_from_start_to_goal(recorded) -> None:
    world, query, duration, messages = recorded
    frame = SceneFrame.of(world)
    moves: dict[str, list[tuple[float, list[float]]]] = {"/robots/a": [], "/robots/b": []}
    for m in messages:
        if m.type == "SetPositionMessage" and m.name in moves:
            moves[m.name].append((m.time, m.body["position"]))
    # Parked at the start at t = 0, then 10 frames (2 s at 5 a second) from 1.5 s on; the
    # first frame repeats the parked position and viser drops repeats.
    times_a = [t for t, _ in moves["/robots/a"]]
    assert times_a == [t for t, _ in moves["/robots/b"]]
    assert times_a[0] == 0.0 and len(times_a) == 10
    assert times_a[1:] == pytest.approx([1.5 + 0.2 * i for i in range(1, 10)])
    for key in ("a", "b"):
        track = moves[f"/robots/{key}"]
        assert np.allclose(track[0][1][:2], np.array(query.start) - frame.centre)
        assert np.allclose(track[-1][1][:2], np.array(query.goal) - frame.centre)
    assert duration == pytest.approx(1.5 + 2.0 + 1.5)


def test_the_look_is_lit_without_an_environment_map_and_without_a_share_button(recorded) -> None:
    _, _, _, messages = recorded
    env = [m for m in messages if m.type == "EnvironmentMapMessage"]
    assert env and env[-1].body["hdri_data"] is None
    theme = [m for m in messages if m.type == "ThemeConfigurationMessage"][-1]
    assert theme.body["show_share_button"] is False
    assert any(m.type == "DirectionalLightMessage" for m in messages)


def test_a_drape_colours_the_ground_in_place_of_the_classes() -> None:
    world = small_world()
    red = np.zeros((*world.shape, 3), np.uint8)
    red[..., 0] = 200
    query = QueryScene(
        world=world,
        start=(1.5, 1.5),
        goal=(14.5, 10.5),
        a=make_query(world).a,
        b=make_query(world).b,
        drape=red,
    )
    _, messages = read_recording(record_query_scene(query, animate=False))
    colours = np.unique(glb_attribute(terrain_glb(messages), "COLOR_0")[:, :3], axis=0)
    assert colours.tolist() == [srgb_to_linear(np.array([200, 0, 0], np.uint8)).tolist()]


def test_a_query_off_the_map_or_with_a_one_point_trajectory_is_refused() -> None:
    world = small_world()
    q = make_query(world)
    with pytest.raises(ValueError, match="start .* is off the map"):
        QueryScene(world=world, start=(-5.0, 1.0), goal=q.goal, a=q.a, b=q.b)
    with pytest.raises(ValueError, match="Trajectory B must be at least two"):
        QueryScene(world=world, start=q.start, goal=q.goal, a=q.a, b=q.b[:1])
    with pytest.raises(ValueError, match="drape"):
        QueryScene(
            world=world,
            start=q.start,
            goal=q.goal,
            a=q.a,
            b=q.b,
            drape=np.zeros((2, 2, 3), np.uint8),
        )


@settings(max_examples=40, deadline=None)
@given(
    n_points=st.integers(2, 30),
    n_frames=st.integers(2, 50),
    seed=st.integers(0, 2**16),
)
def test_resampling_takes_equal_steps_from_the_first_point_to_the_last(
    n_points: int, n_frames: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    path = np.column_stack([rng.uniform(0, 100, (n_points, 2)), rng.uniform(0, 5, n_points)])
    out = resample_in_step(path, n_frames)
    assert out.shape == (n_frames, 4)
    assert np.allclose(out[0, :3], path[0]) and np.allclose(out[-1, :3], path[-1])
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    if length > 1e-6:
        # Steps along the path are equal; straight-line steps between frames never exceed them.
        steps = np.linalg.norm(np.diff(out[:, :3], axis=0), axis=1)
        assert np.all(steps <= length / (n_frames - 1) + 1e-6)
    assert np.all(np.abs(out[:, 3]) <= np.pi + 1e-9)


def test_the_cache_builds_a_recording_once_and_serves_it_after(tmp_path) -> None:
    cache = RecordingCache(tmp_path)
    query = make_query(small_world())
    calls: list[int] = []

    def build() -> bytes:
        calls.append(1)
        return record_query_scene(query, animate=False)

    first = cache.get("q-1", build)
    mtime = first.stat().st_mtime_ns
    second = cache.get("q-1", build)
    assert first == second and second.stat().st_mtime_ns == mtime
    assert calls == [1] and cache.builds == 1
    assert "q-1" in cache and "q-2" not in cache
    # A new cache object on the same directory (another process) finds it on disk too.
    assert RecordingCache(tmp_path).get("q-1", build) == first and calls == [1]
    read_recording(first.read_bytes())  # a whole, readable recording


def test_concurrent_first_requests_build_once(tmp_path) -> None:
    cache = RecordingCache(tmp_path)
    calls: list[int] = []
    gate = threading.Event()

    def build() -> bytes:
        calls.append(1)
        gate.wait(1.0)
        return b"recording"

    threads = [threading.Thread(target=cache.get, args=("same", build)) for _ in range(4)]
    for t in threads:
        t.start()
    gate.set()
    for t in threads:
        t.join()
    assert calls == [1]
    assert cache.path("same").read_bytes() == b"recording"
    assert list(cache.root.glob(".*.part")) == []


def test_a_failed_build_leaves_nothing_behind(tmp_path) -> None:
    cache = RecordingCache(tmp_path)

    def fail() -> bytes:
        raise ValueError("no such pair")

    with pytest.raises(ValueError, match="no such pair"):
        cache.get("q", fail)
    assert "q" not in cache


@pytest.mark.parametrize("key", ["", "../etc", "a/b", ".hidden", "x" * 200])
def test_cache_keys_are_plain_names(tmp_path, key: str) -> None:
    with pytest.raises(ValueError, match="recording key"):
        RecordingCache(tmp_path).path(key)


def test_the_live_viewer_shows_a_sessions_pair_or_says_what_is_wrong() -> None:
    from viewer.live import with_adversary_view

    world = small_world()
    pairs = {"s1": make_query(world), "s2": make_query(world, adversary=None)}

    def pair_for_session(session_id: str) -> QueryScene:
        if session_id not in pairs:
            raise KeyError(f"There is no session '{session_id}'.")
        return pairs[session_id]

    live = start_live_viewer(0, pair_for_session=pair_for_session)
    try:
        live.show_session("  ")
        assert live.showing == "Type a session id first."
        live.show_session("nope")
        assert "no session 'nope'" in live.showing
        live.show_session("s1", adversary_view=True)
        assert "session s1" in live.showing
        _, messages = read_recording(live.server.get_scene_serializer().serialize())
        tinted = with_adversary_view(pairs["s1"])
        assert tinted.drape is not None and tinted.drape.shape == (*world.shape, 3)
        _, same = read_recording(record_query_scene(tinted, animate=False))
        _, untinted = read_recording(record_query_scene(pairs["s1"], animate=False))
        assert terrain_glb(messages) == terrain_glb(same) != terrain_glb(untinted)
        live.show_session("s2", adversary_view=True)  # no adversary: shown without a tint
        assert "session s2" in live.showing
    finally:
        live.stop()


def test_the_live_viewer_serves_on_loopback_and_shows_a_pair_then_a_mission() -> None:
    live = start_live_viewer(0)
    try:
        assert live.host == "127.0.0.1" and live.port > 0
        with urllib.request.urlopen(live.url + "/", timeout=10) as response:
            assert b"<title>Viser</title>" in response.read()
        world = small_world()
        live.show_query(make_query(world), title="session s1")
        assert "session s1" in live.showing
        assert live.server.scene.get_handle_by_name("/trajectories/b") is not None

        path = np.array([[1.5, 1.5], [8.5, 1.5], [14.5, 10.5]])
        costmap = np.full((*world.shape, 3), 90, np.uint8)
        live.show_path(world, path, start=(1.5, 1.5), goal=(14.5, 10.5), costmap=costmap)
        assert live.server.scene.get_handle_by_name("/trajectories/b") is None
        _, messages = read_recording(live.server.get_scene_serializer().serialize())
        lines = by_name(messages, "LineSegmentsMessage")
        assert lines["/mission/path"].body["props"]["colors"].tolist() == list(MISSION_COLOR)
        # Software WebGL renders an environment map washed out; the share button is a public tunnel.
        assert [m.body["hdri_data"] for m in messages if m.type == "EnvironmentMapMessage"][
            -1
        ] is None
        theme = [m for m in messages if m.type == "ThemeConfigurationMessage"][-1]
        assert theme.body["show_share_button"] is False
        with pytest.raises(ValueError, match="goal .* is off the map"):
            live.show_path(world, path, start=(1.5, 1.5), goal=(99.0, 1.0))
    finally:
        live.stop()


def test_later_scenes_of_a_world_reuse_its_ground_but_a_drape_does_not() -> None:
    from viewer.scene import clear_ground_cache

    world = small_world()
    clear_ground_cache()
    first = terrain_glb(read_recording(record_query_scene(make_query(world), animate=False))[1])
    again = terrain_glb(read_recording(record_query_scene(make_query(world), animate=False))[1])
    assert again == first
    grey = np.full((*world.shape, 3), 128, np.uint8)
    q = make_query(world)
    draped = QueryScene(world=world, start=q.start, goal=q.goal, a=q.a, b=q.b, drape=grey)
    assert terrain_glb(read_recording(record_query_scene(draped, animate=False))[1]) != first
    # A different world (one more tree) gets its own ground.
    other = world.replace(labels=np.where(np.arange(16) == 0, 1, world.labels).astype(np.uint8))
    q2 = QueryScene(world=other, start=q.start, goal=q.goal, a=q.a, b=q.b)
    assert terrain_glb(read_recording(record_query_scene(q2, animate=False))[1]) != first
