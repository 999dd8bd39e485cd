"""Scenes: list, demo, upload (with its refusals), summary, images, visibility, delete."""

from __future__ import annotations

import io
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from backend.world import World
from backend.world.formats import npz_bytes, ros_bundle_bytes

SUMMARY_KEYS = {
    "id",
    "name",
    "width",
    "height",
    "resolution",
    "origin",
    "classes",
    "groups",
    "lethal",
}


def _png_size(data: bytes) -> tuple[int, int]:
    with Image.open(io.BytesIO(data)) as im:
        assert im.format == "PNG"
        return im.size


def _scene_files(client: TestClient) -> set[str]:
    root = client.app.state.runtime.data.root  # type: ignore[attr-defined]
    return {p.name for p in (root / "scenes").iterdir()} | {
        p.name for p in (root / "tmp").iterdir()
    }


def _upload(client: TestClient, name: str, data: bytes) -> Any:
    return client.post(
        "/api/scenes/upload", files={"file": (name, data, "application/octet-stream")}
    )


def test_the_demo_scene_is_there_from_the_start(
    client: TestClient, scene_id: str, world: World
) -> None:
    scenes = client.get("/api/scenes").json()
    assert scenes[0]["id"] == scene_id
    s = client.get(f"/api/scenes/{scene_id}").json()
    assert SUMMARY_KEYS <= set(s)
    assert (s["width"], s["height"]) == (64, 64)
    assert s["classes"] == list(world.classes)
    assert s["groups"] == {k: list(v) for k, v in world.groups.items()}
    assert s["lethal"] == list(world.lethal)
    assert s["origin"] == list(world.origin)


def test_create_a_demo_scene(client: TestClient, admin: dict[str, str]) -> None:
    body = {"name": "tiny", "demo": {"seed": 7, "size": 64}}
    refused = client.post("/api/scenes", json=body)
    assert refused.status_code == 401 and "admin" in refused.json()["detail"]
    r = client.post("/api/scenes", json=body, headers=admin)
    assert r.status_code == 201
    body = r.json()
    assert body["name"] == "tiny" and body["width"] == 64 and body["height"] == 64
    assert body["id"] in {s["id"] for s in client.get("/api/scenes").json()}


@pytest.mark.parametrize("demo", [{"size": 10}, {"size": 99999}, {"seed": "x"}])
def test_a_demo_outside_the_schema_is_a_422(
    client: TestClient, admin: dict[str, str], demo: dict[str, Any]
) -> None:
    assert client.post("/api/scenes", json={"demo": demo}, headers=admin).status_code == 422


def test_upload_a_native_npz_keeps_its_arrays(
    client: TestClient, make_flat_world: Callable[..., World]
) -> None:
    w = make_flat_world(
        12,
        10,
        cells={"tree": [(2, 3)], "building": [(5, 5)]},
        heights={"tree": 4.0},
        name="yard",
        attribution="drawn by hand for this test",
    )
    r = _upload(client, "yard.npz", npz_bytes(w))
    assert r.status_code == 201, r.text
    s = r.json()
    assert (s["width"], s["height"], s["name"]) == (10, 12, "yard")
    assert s["lethal"] == ["building"]
    assert s["attribution"] == "drawn by hand for this test"
    png = client.get(f"/api/scenes/{s['id']}/map.png")
    assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    assert _png_size(png.content) == (10, 12)


def test_upload_a_ros_bundle(client: TestClient, make_flat_world: Callable[..., World]) -> None:
    w = make_flat_world(8, 8, cells={"water": [(0, 0), (0, 1)]}, name="pond")
    r = _upload(client, "pond.zip", ros_bundle_bytes(w))
    assert r.status_code == 201, r.text
    assert (r.json()["width"], r.json()["height"]) == (8, 8)


@pytest.mark.parametrize(
    ("name", "data", "words"),
    [
        ("broken.npz", b"this is not a zip archive", "npz"),
        ("broken.zip", b"PK\x03\x04 truncated", "zip"),
        ("map.tif", b"II*\x00", ".npz"),
        ("empty.npz", b"", "empty"),
    ],
)
def test_a_malformed_upload_is_a_400_and_leaves_nothing(
    client: TestClient, name: str, data: bytes, words: str
) -> None:
    before_files = _scene_files(client)
    before = len(client.get("/api/scenes").json())
    r = _upload(client, name, data)
    assert r.status_code == 400
    assert words.lower() in r.json()["detail"].lower()
    assert len(client.get("/api/scenes").json()) == before
    assert _scene_files(client) == before_files


def test_an_npz_missing_a_key_names_it(client: TestClient) -> None:
    buf = io.BytesIO()
    np.savez(buf, labels=np.zeros((4, 4), np.uint8))
    r = _upload(client, "partial.npz", buf.getvalue())
    assert r.status_code == 400
    assert "classes" in r.json()["detail"]


def test_an_upload_over_the_limit_is_a_413_and_leaves_nothing(client: TestClient) -> None:
    before_files = _scene_files(client)
    r = _upload(client, "huge.npz", b"\0" * 2_100_000)
    assert r.status_code == 413
    assert "MB" in r.json()["detail"]
    assert _scene_files(client) == before_files


def test_a_body_far_over_the_limit_is_cut_off_with_a_413(client: TestClient) -> None:
    before_files = _scene_files(client)
    r = _upload(client, "huge.npz", b"\0" * 3_200_000)
    assert r.status_code == 413
    assert "MB" in r.json()["detail"]

    def chunks() -> Iterator[bytes]:  # no declared length: cut off while it streams
        yield b"--xyz\r\nContent-Disposition: form-data; name=file; filename=big.npz\r\n\r\n"
        for _ in range(40):
            yield b"\0" * 100_000

    r = client.post(
        "/api/scenes/upload",
        content=chunks(),
        headers={"content-type": "multipart/form-data; boundary=xyz"},
    )
    assert r.status_code == 413
    assert "MB" in r.json()["detail"]
    assert _scene_files(client) == before_files


def test_an_upload_without_a_file_is_a_422(client: TestClient) -> None:
    assert client.post("/api/scenes/upload", data={"name": "x"}).status_code == 422


def test_unknown_scene_is_a_404_everywhere(client: TestClient, admin: dict[str, str]) -> None:
    for method, path, kw in [
        ("get", "/api/scenes/nope", {}),
        ("get", "/api/scenes/nope/map.png", {}),
        ("post", "/api/scenes/nope/visibility", {"json": {"adversary": [1, 1]}}),
        ("delete", "/api/scenes/nope", {"headers": admin}),
    ]:
        r = getattr(client, method)(path, **kw)
        assert r.status_code == 404, path
        assert "nope" in r.json()["detail"]


def test_visibility_gives_the_fraction_and_an_image(
    client: TestClient, scene_id: str, world: World
) -> None:
    from backend.sight import visibility

    r = client.post(f"/api/scenes/{scene_id}/visibility", json={"adversary": [32.0, 32.0]})
    assert r.status_code == 200
    body = r.json()
    expected = visibility(world, [32.0, 32.0]).visible_fraction
    assert body["visible_fraction"] == pytest.approx(expected)
    img = client.get(body["image"])
    assert img.status_code == 200 and _png_size(img.content) == (64, 64)


def test_visibility_is_cached_on_disk_and_rebuilt_if_missing(
    client: TestClient, scene_id: str
) -> None:
    runtime = client.app.state.runtime  # type: ignore[attr-defined]
    body = {"adversary": [20.5, 40.5], "eye_height": 3.0}
    first = client.post(f"/api/scenes/{scene_id}/visibility", json=body).json()
    files = list((runtime.data.root / "cache" / "visibility").glob("*.npz"))
    assert files
    for f in files:
        f.unlink()
    runtime.clear_caches()
    again = client.post(f"/api/scenes/{scene_id}/visibility", json=body).json()
    assert again == first
    assert list((runtime.data.root / "cache" / "visibility").glob("*.npz"))


@pytest.mark.parametrize(
    ("body", "status"),
    [
        ({"adversary": [500.0, 1.0]}, 400),
        ({"adversary": [1.0]}, 422),
        ({"adversary": [1.0, 1.0], "eye_height": -1}, 422),
        ({}, 422),
    ],
)
def test_visibility_refusals(
    client: TestClient, scene_id: str, body: dict[str, Any], status: int
) -> None:
    r = client.post(f"/api/scenes/{scene_id}/visibility", json=body)
    assert r.status_code == status
    if status == 400:
        assert "adversary" in r.json()["detail"] and "off the map" in r.json()["detail"]


def test_delete_a_scene_needs_the_admin_token(
    client: TestClient, admin: dict[str, str], open_ground: Callable[[World], np.ndarray]
) -> None:
    from backend.world.demo import demo_world

    sid = client.post("/api/scenes", json={"demo": {"size": 64, "seed": 2}}, headers=admin).json()[
        "id"
    ]
    ground = open_ground(demo_world(seed=2, size=64))
    assert client.delete(f"/api/scenes/{sid}").status_code == 401
    assert (
        client.delete(f"/api/scenes/{sid}", headers={"Authorization": "Bearer wrong"}).status_code
        == 401
    )
    pts = [
        ground[np.argmin(ground.sum(axis=1))].tolist(),
        ground[np.argmax(ground.sum(axis=1))].tolist(),
    ]
    made = client.post("/api/sessions", json={"scene_id": sid, "annotator": "x", "mode": "traversability",
                                              "start": pts[0], "goal": pts[1], "n_candidates": 3})  # fmt: skip
    assert made.status_code == 201, made.text
    weights = {g: 1.0 for g in client.get(f"/api/scenes/{sid}").json()["groups"]}
    cm = client.post(
        "/api/costmaps", json={"scene_id": sid, "traversability": {"weights": weights}}
    )
    assert cm.status_code == 201
    assert client.delete(f"/api/scenes/{sid}", headers=admin).status_code == 204
    assert client.get(f"/api/scenes/{sid}").status_code == 404
    # Everything made on the scene goes with it.
    assert client.get(f"/api/costmaps/{cm.json()['id']}").status_code == 404
    assert client.get(f"/api/sessions/{made.json()['id']}").status_code == 404
    root = client.app.state.runtime.data.root  # type: ignore[attr-defined]
    assert not (root / "scenes" / f"{sid}.npz").exists()
