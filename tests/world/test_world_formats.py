"""World files: each format round-trips, and every malformed file fails with a clear sentence."""

from __future__ import annotations

import io
import json
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from PIL import Image

from backend.world import World
from backend.world.formats import (
    NPZ_KEYS,
    WorldFormatError,
    load_npz,
    load_ros_bundle,
    load_semantic_image,
    load_world,
    npz_bytes,
    parse_pgm,
    pgm_bytes,
    ros_bundle_bytes,
    save_npz,
    save_ros_bundle,
    save_semantic_image,
)


def small_world() -> World:
    """3 x 4, three classes, non-trivial heights, origin and resolution."""
    return World(
        classes=("grass", "tree", "water"),
        labels=np.array([[0, 1, 1, 2], [0, 0, 2, 2], [1, 0, 0, 2]], np.uint8),
        elevation=np.array([[1.0, 1.5, 1.25, 0.0], [2.0, 1.0, 0.0, 0.0], [3.0, 2.5, 0.5, -0.5]]),
        object_height=np.array([[0, 7.5, 6.0, 0], [0, 0, 0, 0], [9.0, 0, 0, 0]]),
        groups={"tree": ("tree",), "water": ("water",)},
        lethal=("tree",),
        resolution=0.5,
        origin=(100.0, -20.0),
        name="small",
    )


def assert_same_world(a: World, b: World, height_tol: float = 0.0) -> None:
    assert a.classes == b.classes
    assert np.array_equal(a.labels, b.labels)
    assert a.groups == b.groups
    assert a.lethal == b.lethal
    assert a.resolution == b.resolution and a.origin == b.origin
    assert np.allclose(a.elevation, b.elevation, atol=height_tol, rtol=0)
    assert np.allclose(a.object_height, b.object_height, atol=height_tol, rtol=0)


# --------------------------------------------------------------------- native .npz
def test_npz_round_trip_from_path_and_bytes(tmp_path: Path) -> None:
    w = small_world()
    path = save_npz(w, tmp_path / "w.npz")
    back = load_npz(path)
    assert_same_world(w, back)
    assert back.fingerprint == w.fingerprint
    assert back.name == "w"  # named after the file; the format has no name key
    assert_same_world(w, load_npz(path.read_bytes()))


def test_npz_has_exactly_the_documented_keys_and_types(tmp_path: Path) -> None:
    path = save_npz(small_world(), tmp_path / "w.npz")
    with np.load(path, allow_pickle=False) as npz:
        assert sorted(npz.files) == sorted(NPZ_KEYS)
        assert npz["labels"].dtype == np.uint8 and npz["labels"].shape == (3, 4)
        assert npz["classes"].dtype.kind == "U" and list(npz["classes"]) == [
            "grass",
            "tree",
            "water",
        ]
        assert npz["elevation"].dtype == np.float32
        assert npz["object_height"].dtype == np.float32
        assert npz["resolution"].shape == () and float(npz["resolution"]) == 0.5
        assert npz["origin"].shape == (2,) and list(npz["origin"]) == [100.0, -20.0]
        assert json.loads(str(npz["groups"])) == {"tree": ["tree"], "water": ["water"]}
        assert npz["lethal"].dtype.kind == "U" and list(npz["lethal"]) == ["tree"]


def test_npz_round_trip_of_the_demo_world(demo_world_64: World) -> None:
    assert_same_world(demo_world_64, load_npz(npz_bytes(demo_world_64)))


def _npz(**arrays: object) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def _valid_arrays() -> dict[str, object]:
    with np.load(io.BytesIO(npz_bytes(small_world())), allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"labels": None}, "lacks the key"),
        ({"groups": None, "lethal": None}, "lacks the key.*groups, lethal"),
        ({"labels": np.zeros((3, 4), np.int64)}, "'labels' must be uint8; got int64"),
        ({"elevation": np.zeros((3, 4), np.int32)}, "'elevation' must be float32; got int32"),
        ({"object_height": np.zeros((2, 4), np.float32)}, r"'object_height' has shape \(2, 4\)"),
        ({"classes": np.arange(3)}, "'classes' must be a 1-D array of strings"),
        ({"origin": np.zeros(3)}, "'origin' must be two numbers"),
        ({"resolution": np.array([1.0, 2.0])}, "'resolution' must be one number"),
        ({"groups": np.array("{not json")}, "'groups' is not valid JSON"),
        ({"groups": np.array('{"tree": ["oak"]}')}, "names class 'oak'"),
        ({"groups": np.array('{"tree": []}')}, "Group 'tree' is empty"),
        ({"lethal": np.array(["lava"])}, "Lethal class 'lava'"),
        ({"labels": np.full((3, 4), 7, np.uint8)}, "class index 7"),
        ({"elevation": np.full((3, 4), np.nan, np.float32)}, "not finite"),
        ({"object_height": np.full((3, 4), -1, np.float32)}, "negative"),
        ({"resolution": np.float64(0.0)}, "resolution must be a positive"),
        ({"labels": np.zeros((1, 8193), np.uint8)}, "at most 8192 a side"),
    ],
)
def test_malformed_npz_is_refused_with_a_reason(change: dict, message: str) -> None:
    arrays = _valid_arrays()
    for k, v in change.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    if "labels" in change and change["labels"] is not None and change["labels"].shape == (1, 8193):
        arrays["elevation"] = np.zeros((1, 8193), np.float32)
        arrays["object_height"] = np.zeros((1, 8193), np.float32)
    with pytest.raises(WorldFormatError, match=message):
        load_npz(_npz(**arrays))


def test_a_huge_array_header_is_refused_before_anything_is_decompressed() -> None:
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "|u1", "fortran_order": False, "shape": (100_000, 100_000)}
    )
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("labels.npy", header.getvalue())
        for key, value in _valid_arrays().items():
            if key != "labels":
                one = io.BytesIO()
                np.save(one, value)
                zf.writestr(f"{key}.npy", one.getvalue())
    with pytest.raises(
        WorldFormatError, match=r"'labels' has shape \(100000, 100000\); at most 8192"
    ):
        load_npz(buf.getvalue())


def test_object_arrays_are_never_unpickled() -> None:
    arrays = _valid_arrays()
    arrays["classes"] = np.array(["grass", "tree", "water"], dtype=object)
    with pytest.raises(WorldFormatError, match="cannot be read"):
        load_npz(_npz(**arrays))


@pytest.mark.parametrize("cut", [0.5, 0.9, 0.99])
def test_truncated_npz_is_refused(cut: float) -> None:
    data = npz_bytes(small_world())
    with pytest.raises(WorldFormatError, match="native world file"):
        load_npz(data[: int(len(data) * cut)])


def test_not_an_npz_and_missing_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(WorldFormatError, match=r"not a \.npz archive \(a zip of arrays") as err:
        load_npz(b"hello world")
    assert "pickle" not in str(err.value)
    with pytest.raises(WorldFormatError, match="not a readable .npz"):
        load_npz(b"PK\x03\x04 a broken zip")
    with pytest.raises(WorldFormatError, match="There is no native .npz world file at"):
        load_npz(tmp_path / "missing.npz")
    one = io.BytesIO()
    np.save(one, np.zeros(3))
    with pytest.raises(WorldFormatError, match="single .npy array"):
        load_npz(one.getvalue())


def test_attribution_is_kept_when_there_is_one(tmp_path: Path) -> None:
    w = small_world().replace(attribution="© OpenStreetMap contributors")
    assert load_npz(npz_bytes(w)).attribution == w.attribution
    assert load_ros_bundle(ros_bundle_bytes(w)).attribution == w.attribution


def test_wrong_format_error_is_a_value_error() -> None:
    assert issubclass(WorldFormatError, ValueError)


# --------------------------------------------------------------------- PGM
def test_pgm_round_trip_8_and_16_bit() -> None:
    a8 = np.array([[0, 255, 3], [4, 5, 6]], np.uint8)
    data = pgm_bytes(a8)
    assert data.startswith(b"P5\n3 2\n255\n") and len(data) == 11 + 6
    assert np.array_equal(parse_pgm(data), a8)
    a16 = np.array([[0, 65535], [256, 1]], np.uint16)
    data16 = pgm_bytes(a16)
    assert data16.endswith(b"\x00\x00\xff\xff\x01\x00\x00\x01")  # big-endian samples
    assert np.array_equal(parse_pgm(data16), a16)


def test_pgm_with_header_comments_is_read() -> None:
    data = b"P5\n# written by GIMP\n2 1\n# max\n255\n\x00\xff"
    assert np.array_equal(parse_pgm(data), [[0, 255]])


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"P2\n2 1\n255\n0 255\n", "not a binary PGM"),
        (b"P5\n2 1\n", "incomplete PGM header"),
        (b"P5\n2 x\n255\n\x00\x00", "malformed PGM header"),
        (b"P5\n4 4\n255\n\x00\x00", "truncated"),
        (b"P5\n9000 1\n255\n", "at most 8192"),
    ],
)
def test_bad_pgm_is_refused(data: bytes, message: str) -> None:
    with pytest.raises(WorldFormatError, match=message):
        parse_pgm(data)


# --------------------------------------------------------------------- ROS bundle
def _mask_yaml(image: str, origin: list[float], resolution: float = 1.0) -> str:
    return yaml.safe_dump(
        {
            "image": image,
            "resolution": resolution,
            "origin": [*origin[:2], 0.0],
            "negate": 0,
            "occupied_thresh": 0.65,
            "free_thresh": 0.196,
            "mode": "trinary",
        }
    )


def _bundle(
    masks: dict[str, np.ndarray],
    scene_extra: dict | None = None,
    extra_files: dict | None = None,
    mask_origin: list[float] | None = None,
) -> bytes:
    """A hand-made bundle: one mask (0/255 uint8) per class, placed at the scene's origin."""
    scene = {
        "name": "hand-made",
        "resolution": 1.0,
        "origin": [0.0, 0.0],
        "groups": {},
        "lethal": [],
        "layers": {c: f"masks/{c}.yaml" for c in masks},
    }
    scene.update(scene_extra or {})
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("scene.yaml", yaml.safe_dump(scene, sort_keys=False))
        for c, m in masks.items():
            origin = mask_origin or scene["origin"]
            zf.writestr(f"masks/{c}.yaml", _mask_yaml(f"{c}.pgm", origin))
            zf.writestr(f"masks/{c}.pgm", pgm_bytes(m.astype(np.uint8)))
        for name, blob in (extra_files or {}).items():
            zf.writestr(name, blob)
    return buf.getvalue()


GRASS_MASK = np.array([[255, 0, 0], [255, 255, 0]])
ROCK_MASK = np.array([[0, 255, 255], [0, 0, 255]])


def test_a_hand_made_bundle_loads_exactly() -> None:
    w = load_ros_bundle(
        _bundle(
            {"grass": GRASS_MASK, "rock": ROCK_MASK},
            {"groups": {"rock": ["rock"]}, "lethal": ["rock"], "origin": [5.0, 6.0, 0.0]},
        )
    )
    assert w.classes == ("grass", "rock")
    assert np.array_equal(w.labels, [[0, 1, 1], [0, 0, 1]])
    assert w.groups == {"rock": ("rock",)} and w.lethal == ("rock",)
    assert w.origin == (5.0, 6.0) and w.name == "hand-made"
    assert np.all(w.elevation == 0) and np.all(w.object_height == 0)


def test_ros_bundle_round_trip_exact_with_npy_heights(tmp_path: Path) -> None:
    w = small_world()
    path = save_ros_bundle(w, tmp_path / "w.zip")
    back = load_ros_bundle(path)
    assert_same_world(w, back)
    assert back.name == "small"
    assert_same_world(w, load_ros_bundle(path.read_bytes()))


def test_ros_bundle_round_trip_with_16_bit_pgm_heights(tmp_path: Path) -> None:
    w = small_world()
    back = load_ros_bundle(save_ros_bundle(w, tmp_path / "w.zip", heights="pgm"))
    for key in ("elevation", "object_height"):
        a, b = getattr(w, key), getattr(back, key)
        assert np.abs(a - b).max() <= float(np.ptp(a)) / 65535
    assert back.classes == w.classes and np.array_equal(back.labels, w.labels)
    assert back.elevation.min() == pytest.approx(-0.5) and back.elevation.max() == pytest.approx(
        3.0
    )


def test_ros_bundle_layout_is_map_server_compatible(tmp_path: Path) -> None:
    path = save_ros_bundle(small_world(), tmp_path / "w.zip", heights="pgm")
    with zipfile.ZipFile(path) as zf:
        scene = yaml.safe_load(zf.read("scene.yaml"))
        assert scene["name"] == "small" and scene["resolution"] == 0.5
        assert scene["origin"] == [100.0, -20.0]
        assert scene["groups"] == {"tree": ["tree"], "water": ["water"]}
        assert scene["lethal"] == ["tree"]
        assert list(scene["layers"]) == ["grass", "tree", "water"]
        assert scene["elevation"] == {"image": "elevation.pgm", "min": -0.5, "max": 3.0}
        meta = yaml.safe_load(zf.read(scene["layers"]["tree"]))
        assert meta["image"] == "tree.pgm" and meta["origin"] == [100.0, -20.0, 0.0]
        assert {"resolution", "negate", "occupied_thresh", "free_thresh", "mode"} <= set(meta)
        mask = parse_pgm(zf.read("masks/tree.pgm"))
        assert np.array_equal(mask == 255, small_world().labels == 1)  # white = present
        assert set(np.unique(mask)) == {0, 255}


def test_ros_bundle_round_trip_of_the_demo_world(demo_world_64: World) -> None:
    assert_same_world(demo_world_64, load_ros_bundle(ros_bundle_bytes(demo_world_64)))


def test_negated_masks_are_honoured() -> None:
    data = _bundle({"grass": 255 - GRASS_MASK, "rock": ROCK_MASK})
    # Rewrite the grass mask YAML with negate: 1 (black = present).
    buf = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, zipfile.ZipFile(buf, "w") as dst:
        for info in src.infolist():
            blob = src.read(info)
            if info.filename == "masks/grass.yaml":
                meta = yaml.safe_load(blob)
                meta["negate"] = 1
                blob = yaml.safe_dump(meta).encode()
            dst.writestr(info.filename, blob)
    assert np.array_equal(load_ros_bundle(buf.getvalue()).labels, [[0, 1, 1], [0, 0, 1]])


def test_overlapping_masks_name_both_classes_and_a_cell() -> None:
    rock = ROCK_MASK.copy()
    rock[1, 0] = 255
    with pytest.raises(
        WorldFormatError, match=r"masks of 'grass' and 'rock' overlap at cell \(row 1, col 0\)"
    ):
        load_ros_bundle(_bundle({"grass": GRASS_MASK, "rock": rock}))


def test_a_cell_in_no_mask_is_named() -> None:
    rock = ROCK_MASK.copy()
    rock[0, 2] = 0
    with pytest.raises(WorldFormatError, match=r"no mask covers cell \(row 0, col 2\)"):
        load_ros_bundle(_bundle({"grass": GRASS_MASK, "rock": rock}))


def test_a_mask_placed_elsewhere_is_refused() -> None:
    data = _bundle({"grass": np.full((2, 3), 255)}, {"origin": [10.0, 0.0]}, mask_origin=[0.0, 0.0])
    with pytest.raises(WorldFormatError, match=r"origin \[0, 0\] but the scene has \[10, 0\]"):
        load_ros_bundle(data)


def test_masks_of_different_sizes_are_refused() -> None:
    with pytest.raises(WorldFormatError, match="all masks must agree"):
        load_ros_bundle(_bundle({"grass": GRASS_MASK, "rock": np.zeros((3, 3))}))


def test_a_missing_mask_file_is_named() -> None:
    data = _bundle(
        {"grass": GRASS_MASK}, {"layers": {"grass": "masks/grass.yaml", "rock": "masks/rock.yaml"}}
    )
    with pytest.raises(
        WorldFormatError, match="'masks/rock.yaml', but the bundle has no such file"
    ):
        load_ros_bundle(data)


def test_a_missing_mask_image_is_named() -> None:
    buf = io.BytesIO()
    with (
        zipfile.ZipFile(io.BytesIO(_bundle({"grass": np.full((2, 3), 255)}))) as src,
        zipfile.ZipFile(buf, "w") as dst,
    ):
        for info in src.infolist():
            if info.filename != "masks/grass.pgm":
                dst.writestr(info.filename, src.read(info))
    with pytest.raises(WorldFormatError, match="mask image of class 'grass' 'masks/grass.pgm'"):
        load_ros_bundle(buf.getvalue())


@pytest.mark.parametrize(
    ("scene_extra", "message"),
    [
        ({"resolution": "fine"}, "'resolution' must be a finite number"),
        ({"resolution": -1.0}, "'resolution' must be a positive number"),
        ({"origin": [1.0]}, "'origin' must be"),
        ({"origin": [0.0, 0.0, 1.57]}, "non-zero yaw"),
        ({"layers": {}}, "'layers' must map each class"),
        ({"layers": ["grass"]}, "'layers' must map each class"),
        ({"groups": {"g": ["lava"]}}, "names class 'lava'"),
        ({"lethal": "grass"}, "'lethal' must be a list"),
        ({"elevation": "elevation.npy"}, "'elevation.npy', but the bundle has no such file"),
        ({"elevation": {"image": "e.pgm"}}, "'elevation' min must be a finite number"),
        ({"elevation": 3}, "'elevation' must be a .npy path"),
    ],
)
def test_bad_scene_fields_are_refused(scene_extra: dict, message: str) -> None:
    with pytest.raises(WorldFormatError, match=message):
        load_ros_bundle(_bundle({"grass": np.full((2, 3), 255)}, scene_extra))


def test_height_raster_of_the_wrong_shape_is_refused() -> None:
    npy = io.BytesIO()
    np.save(npy, np.zeros((3, 3), np.float32))
    data = _bundle(
        {"grass": np.full((2, 3), 255)}, {"elevation": "e.npy"}, {"e.npy": npy.getvalue()}
    )
    with pytest.raises(
        WorldFormatError, match=r"elevation raster is \(3, 3\) but the masks are \(2, 3\)"
    ):
        load_ros_bundle(data)


def test_bad_yaml_names_the_file_and_line() -> None:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("scene.yaml", "name: x\nlayers: {grass: [unclosed\n")
    with pytest.raises(WorldFormatError, match="'scene.yaml' is not valid YAML at line"):
        load_ros_bundle(buf.getvalue())


def test_bundle_without_scene_yaml_is_refused() -> None:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("readme.txt", "hi")
    with pytest.raises(WorldFormatError, match="has no scene.yaml"):
        load_ros_bundle(buf.getvalue())


def test_a_bundle_inside_one_folder_is_found() -> None:
    buf = io.BytesIO()
    with (
        zipfile.ZipFile(io.BytesIO(_bundle({"grass": GRASS_MASK, "rock": ROCK_MASK}))) as src,
        zipfile.ZipFile(buf, "w") as dst,
    ):
        for info in src.infolist():
            dst.writestr("exported/" + info.filename, src.read(info))
    assert load_ros_bundle(buf.getvalue()).classes == ("grass", "rock")


@pytest.mark.parametrize("cut", [0.3, 0.8, 0.97])
def test_truncated_zip_is_refused(cut: float) -> None:
    data = ros_bundle_bytes(small_world())
    with pytest.raises(WorldFormatError, match="ROS bundle"):
        load_ros_bundle(data[: int(len(data) * cut)])


def test_corrupted_member_is_refused() -> None:
    data = bytearray(ros_bundle_bytes(small_world()))
    with zipfile.ZipFile(io.BytesIO(bytes(data))) as zf:
        info = zf.getinfo("masks/tree.pgm")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    data[start + 2] ^= 0xFF
    with pytest.raises(WorldFormatError, match="damaged or truncated: 'masks/tree.pgm'"):
        load_ros_bundle(bytes(data))


# --------------------------------------------------------------------- semantic image
def test_semantic_image_round_trip(tmp_path: Path) -> None:
    w = small_world()
    png, legend = save_semantic_image(w, tmp_path / "w.png", tmp_path / "w.json")
    table = json.loads(legend.read_text())
    assert list(table.values()) == ["grass", "tree", "water"]
    assert all(k.startswith("#") and len(k) == 7 for k in table)
    back = load_semantic_image(
        png, legend, resolution=0.5, origin=(100.0, -20.0), lethal=("tree",), groups=w.groups
    )
    assert back.classes == w.classes and np.array_equal(back.labels, w.labels)
    assert back.resolution == 0.5 and back.origin == (100.0, -20.0)
    # The same through load_world, from bytes and a dict legend.
    again = load_semantic_image(png.read_bytes(), table)
    assert np.array_equal(again.labels, w.labels)


def test_semantic_image_of_the_demo_world_keeps_every_class(
    tmp_path: Path, demo_world_64: World
) -> None:
    png, legend = save_semantic_image(demo_world_64, tmp_path / "d.png", tmp_path / "d.json")
    back = load_world(png, legend=legend)
    assert back.classes == demo_world_64.classes
    assert np.array_equal(back.labels, demo_world_64.labels)
    # Default groups and lethal classes are the defaults, as the classes are the defaults.
    assert back.groups == demo_world_64.groups and back.lethal == demo_world_64.lethal
    assert len(set(json.loads(legend.read_text()))) == len(demo_world_64.classes)


def _png(rgb: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(rgb.astype(np.uint8), "RGB").save(buf, format="PNG")
    return buf.getvalue()


def test_hand_made_image_and_default_groups() -> None:
    rgb = np.zeros((2, 2, 3), np.uint8)
    rgb[0, 0] = (70, 130, 190)
    rgb[1, 1] = (255, 255, 255)
    legend = {"#000000": "grass", "#4682be": "water", "#ffffff": "building"}
    w = load_semantic_image(_png(rgb), legend)
    assert np.array_equal(w.labels, [[1, 0], [0, 2]])
    assert w.classes == ("grass", "water", "building")
    # Only the default groups that name a legend class survive, restricted to those classes.
    assert w.groups == {
        "building_sidewalk_wall_fence": ("building",),
        "water": ("water",),
        "grass": ("grass",),
    }
    assert w.lethal == ("building",)
    # A legend class no cell has gives no group: nothing on the map would teach its weight.
    rgb[1, 1] = 0
    w = load_semantic_image(_png(rgb), legend)
    assert w.group_names == ("water", "grass") and w.lethal == ("building",)


def test_unknown_colour_names_the_colour_and_a_cell() -> None:
    rgb = np.zeros((3, 3, 3), np.uint8)
    rgb[2, 1] = (1, 2, 3)
    with pytest.raises(WorldFormatError, match=r"#010203 at cell \(row 2, col 1\).*1 such cell"):
        load_semantic_image(_png(rgb), {"#000000": "grass"})


def test_tolerance_snaps_near_colours() -> None:
    rgb = np.zeros((1, 3, 3), np.uint8)
    rgb[0, 1] = (252, 250, 255)
    rgb[0, 2] = (120, 120, 120)
    legend = {"#000000": "grass", "#ffffff": "building"}
    with pytest.raises(WorldFormatError, match="#787878"):
        load_semantic_image(_png(rgb), legend, tolerance=5)
    rgb[0, 2] = (3, 0, 2)
    assert np.array_equal(load_semantic_image(_png(rgb), legend, tolerance=5).labels, [[0, 1, 0]])


@pytest.mark.parametrize(
    ("legend", "message"),
    [
        (b"not json", "not valid JSON"),
        (b"[]", "must be a JSON object"),
        (b'{"#zzzzzz": "grass"}', "entries must be"),
        (b'{"#000000": "grass", "#000001": "grass"}', "two colours"),
        (b'{"#000000": "grass", "000000": "rock"}', "twice"),
    ],
)
def test_bad_legend_is_refused(legend: bytes, message: str) -> None:
    with pytest.raises(WorldFormatError, match=message):
        load_semantic_image(_png(np.zeros((1, 1, 3))), legend)


def test_unreadable_image_is_refused() -> None:
    with pytest.raises(WorldFormatError, match="not a readable image"):
        load_semantic_image(b"\x89PNG\r\n\x1a\nbroken", {"#000000": "grass"})
    data = _png(np.zeros((40, 40, 3)))
    with pytest.raises(WorldFormatError, match="semantic image"):
        load_semantic_image(data[: len(data) // 2], {"#000000": "grass"})


# --------------------------------------------------------------------- dispatch
def test_load_world_dispatches_on_suffix(tmp_path: Path) -> None:
    w = small_world()
    assert_same_world(w, load_world(save_npz(w, tmp_path / "a.npz")))
    assert_same_world(w, load_world(save_ros_bundle(w, tmp_path / "a.zip")))
    png, legend = save_semantic_image(w, tmp_path / "a.png", tmp_path / "a.json")
    assert np.array_equal(load_world(png, legend=legend).labels, w.labels)
    with pytest.raises(WorldFormatError, match="needs its legend"):
        load_world(png)
    with pytest.raises(WorldFormatError, match="unknown suffix '.tif'"):
        load_world(tmp_path / "a.tif")


# --------------------------------------------------------------------- properties
NAMES = ["grass", "tree", "flower box", "gray sand", "Wet/Sand ü", "road", "a.b", "rock"]


@st.composite
def worlds(draw: st.DrawFn) -> World:
    classes = tuple(draw(st.lists(st.sampled_from(NAMES), min_size=1, max_size=5, unique=True)))
    h, w = draw(st.integers(1, 9)), draw(st.integers(1, 9))
    labels = draw(arrays(np.uint8, (h, w), elements=st.integers(0, len(classes) - 1)))
    heights = st.floats(0, 30, allow_nan=False, width=32)
    object_height = draw(arrays(np.float32, (h, w), elements=heights))
    elevation = draw(arrays(np.float32, (h, w), elements=st.floats(-50, 50, width=32)))
    grouped = draw(st.lists(st.sampled_from(classes), unique=True))
    return World(
        classes=classes,
        labels=labels,
        elevation=elevation,
        object_height=object_height,
        groups={f"g{i}": (c,) for i, c in enumerate(grouped)},
        lethal=tuple(draw(st.lists(st.sampled_from(classes), unique=True))),
        resolution=draw(st.sampled_from([0.1, 0.5, 1.0, 2.5])),
        origin=(draw(st.floats(-1e4, 1e4)), draw(st.floats(-1e4, 1e4))),
        name="w",
    )


@settings(max_examples=40, deadline=None)
@given(worlds())
def test_every_format_round_trips_any_small_world(w: World) -> None:
    assert_same_world(w, load_npz(npz_bytes(w)))
    assert_same_world(w, load_ros_bundle(ros_bundle_bytes(w)))
    with tempfile.TemporaryDirectory() as tmp:
        png, legend = save_semantic_image(w, Path(tmp) / "w.png", Path(tmp) / "w.json")
        back = load_semantic_image(
            png, legend, groups=w.groups, lethal=w.lethal, resolution=w.resolution, origin=w.origin
        )
    assert back.classes == w.classes and np.array_equal(back.labels, w.labels)
