"""World files: the native ``.npz``, the ROS bundle ``.zip``, and a semantic colour image.

- Native ``.npz``: exactly the keys and types of the API's table (labels uint8,
  classes str array, elevation and object_height float32, resolution, origin,
  groups as a JSON string, lethal str array), read with ``allow_pickle=False``.
- ROS bundle ``.zip``: a ``scene.yaml`` (name, resolution, origin, groups, lethal,
  ``layers: {class: mask.yaml}``) where each mask is a ROS map_server map (YAML +
  binary PGM, white = the class is present), and the elevation and object
  heights as 16-bit PGM with their ``min``/``max`` in metres, or as ``.npy``.
- A semantic colour image (PNG) + a legend JSON ``{"#rrggbb": "class"}``, the form
  in which the thesis got its ground-truth map from a segmentation camera.

Every loader takes a path or the file's bytes, checks everything before
building the :class:`~backend.world.model.World`, and raises
:class:`WorldFormatError` (a ``ValueError``) with one sentence saying what is
wrong: a malformed or truncated file never gives a half-made world.
"""

from __future__ import annotations

import io
import json
import os
import re
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image

from backend.world.classes import DEFAULT_GROUPS, DEFAULT_LETHAL
from backend.world.model import World

MAX_SIDE = 8192
"""Largest accepted map side in cells (larger files are refused before they are decoded)."""
MAX_CLASSES = 256

Source = str | os.PathLike[str] | bytes | bytearray | memoryview

NPZ_KEYS = (
    "labels",
    "classes",
    "elevation",
    "object_height",
    "resolution",
    "origin",
    "groups",
    "lethal",
)
"""The keys of the native file, as in the API's table."""

# The map_server thresholds written into every mask YAML (its defaults).
_OCCUPIED_THRESH = 0.65
_FREE_THRESH = 0.196
_MAX_YAML_BYTES = 4 << 20


class WorldFormatError(ValueError):
    """A world file that cannot be read: the message says what is wrong and where."""


# --------------------------------------------------------------------- sources
def _read_source(src: Source, what: str) -> tuple[bytes, str]:
    """The bytes of ``src`` and its file name for messages ("" for bytes)."""
    if isinstance(src, bytes | bytearray | memoryview):
        return bytes(src), ""
    path = Path(os.fspath(src))
    try:
        return path.read_bytes(), path.name
    except FileNotFoundError:
        raise WorldFormatError(f"There is no {what} at '{path}'.") from None
    except IsADirectoryError:
        raise WorldFormatError(f"'{path}' is a directory, not a {what}.") from None
    except OSError as exc:
        raise WorldFormatError(f"The {what} '{path}' cannot be read: {exc.strerror}.") from None


def _where(kind: str, fname: str) -> str:
    return f"{kind} '{fname}'" if fname else kind


def _stem(src: Source) -> str:
    if isinstance(src, bytes | bytearray | memoryview):
        return ""
    return Path(os.fspath(src)).stem


def _check_side(shape: tuple[int, ...], where: str) -> None:
    if len(shape) != 2 or min(shape) < 1:
        raise WorldFormatError(f"{where} must be a non-empty 2-D raster; got shape {shape}.")
    if max(shape) > MAX_SIDE:
        raise WorldFormatError(
            f"{where} is {shape[1]} x {shape[0]} cells; at most {MAX_SIDE} a side is accepted "
            "(crop or downsample the map)."
        )


def _build_world(where: str, **fields: Any) -> World:
    """The world, or a WorldFormatError naming the file when its contents are inconsistent."""
    try:
        return World(**fields)
    except WorldFormatError:
        raise
    except ValueError as exc:
        raise WorldFormatError(f"{where} does not describe a valid world: {exc}") from None


# --------------------------------------------------------------------- native .npz
def save_npz(world: World, path: str | os.PathLike[str]) -> Path:
    """Write ``world`` as a native ``.npz`` (compressed; exactly :data:`NPZ_KEYS`)."""
    path = Path(path)
    with open(path, "wb") as fh:
        fh.write(npz_bytes(world))
    return path


def npz_bytes(world: World) -> bytes:
    """The native ``.npz`` file of ``world`` as bytes."""
    buf = io.BytesIO()
    # Attribution is owed for imported data (OSM...): kept, as one extra key, when there is any.
    arrays: dict[str, Any] = {
        "labels": world.labels,
        "classes": np.array(world.classes, dtype=str),
        "elevation": world.elevation,
        "object_height": world.object_height,
        "resolution": np.float64(world.resolution),
        "origin": np.array(world.origin, np.float64),
        "groups": np.array(json.dumps({k: list(v) for k, v in world.groups.items()})),
        "lethal": np.array(world.lethal, dtype=str).reshape(-1),
    }
    if world.attribution:
        arrays["attribution"] = np.array(world.attribution)
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def load_npz(src: Source, *, name: str | None = None) -> World:
    """Read a native ``.npz`` world from a path or bytes.

    Raises
    ------
    WorldFormatError
        The file is not a readable ``.npz``, a key is missing, a value has the
        wrong type or shape, or the contents do not make a valid world.
    """
    data, fname = _read_source(src, "native .npz world file")
    where = _where("The native world file", fname)
    if not data.startswith((b"PK", b"\x93NUMPY")):
        # numpy would take anything else for a pickle and say so, which misleads.
        raise WorldFormatError(
            f"{where} is not a .npz archive (a zip of arrays, as `stealthnav demo-world --out` writes)."
        )
    try:
        npz = np.load(io.BytesIO(data), allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise WorldFormatError(f"{where} is not a readable .npz archive ({exc}).") from None
    if not isinstance(npz, np.lib.npyio.NpzFile):
        raise WorldFormatError(f"{where} is a single .npy array, not a .npz archive of a world.")
    with npz:
        missing = [k for k in NPZ_KEYS if k not in npz.files]
        if missing:
            raise WorldFormatError(f"{where} lacks the key(s) {', '.join(missing)}.")

        def get(key: str) -> NDArray[Any]:
            _check_npy_size(npz, key, where)
            try:
                return np.asarray(npz[key])
            except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
                raise WorldFormatError(
                    f"{where} is damaged or truncated: key '{key}' cannot be read ({exc})."
                ) from None

        labels = get("labels")
        if labels.dtype != np.uint8:
            raise WorldFormatError(f"{where}: 'labels' must be uint8; got {labels.dtype}.")
        _check_side(labels.shape, f"{where}: 'labels'")
        classes = get("classes")
        if classes.dtype.kind != "U" or classes.ndim != 1:
            raise WorldFormatError(
                f"{where}: 'classes' must be a 1-D array of strings; got {classes.dtype} {classes.shape}."
            )
        heights = {}
        for key in ("elevation", "object_height"):
            arr = get(key)
            if arr.dtype.kind != "f":
                raise WorldFormatError(f"{where}: '{key}' must be float32; got {arr.dtype}.")
            if arr.shape != labels.shape:
                raise WorldFormatError(
                    f"{where}: '{key}' has shape {arr.shape} but 'labels' has {labels.shape}."
                )
            heights[key] = arr
        resolution = get("resolution")
        if resolution.shape != () or resolution.dtype.kind not in "fiu":
            raise WorldFormatError(f"{where}: 'resolution' must be one number (metres per cell).")
        origin = get("origin")
        if origin.shape != (2,) or origin.dtype.kind not in "fiu":
            raise WorldFormatError(
                f"{where}: 'origin' must be two numbers (x, y); got {origin.shape}."
            )
        groups_raw = get("groups")
        if groups_raw.shape != () or groups_raw.dtype.kind != "U":
            raise WorldFormatError(f"{where}: 'groups' must be one JSON string.")
        try:
            groups = json.loads(str(groups_raw))
        except json.JSONDecodeError as exc:
            raise WorldFormatError(f"{where}: 'groups' is not valid JSON ({exc.msg}).") from None
        groups = _check_groups(groups, f"{where}: 'groups'")
        lethal = get("lethal")
        if lethal.ndim != 1 or (lethal.size and lethal.dtype.kind != "U"):
            raise WorldFormatError(f"{where}: 'lethal' must be a 1-D array of class names.")
        stored_name = str(get("name")) if "name" in npz.files else None
        attribution = str(get("attribution")) if "attribution" in npz.files else ""
    return _build_world(
        where,
        classes=tuple(str(c) for c in classes),
        labels=labels,
        elevation=heights["elevation"],
        object_height=heights["object_height"],
        groups=groups,
        lethal=tuple(str(c) for c in lethal),
        resolution=float(resolution),
        origin=(float(origin[0]), float(origin[1])),
        name=name if name is not None else (stored_name or _stem(src)),
        attribution=attribution,
    )


def _check_npy_size(npz: Any, key: str, where: str) -> None:
    """Refuse an array whose header promises more than a map of MAX_SIDE a side, before reading it.

    An upload could otherwise make the server decompress gigabytes.
    """
    member = f"{key}.npy"
    try:
        with npz.zip.open(member) as fh:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
            else:
                shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise WorldFormatError(
            f"{where} is damaged or truncated: key '{key}' cannot be read ({exc})."
        ) from None
    limit = MAX_SIDE * MAX_SIDE * 8
    if any(int(d) > MAX_SIDE for d in shape) or int(np.prod(shape)) * dtype.itemsize > limit:
        raise WorldFormatError(
            f"{where}: '{key}' has shape {tuple(shape)}; at most {MAX_SIDE} a side is accepted "
            "(crop or downsample the map)."
        )


def _check_groups(groups: Any, where: str) -> dict[str, tuple[str, ...]]:
    if not isinstance(groups, Mapping):
        raise WorldFormatError(f"{where} must map group names to lists of classes.")
    out: dict[str, tuple[str, ...]] = {}
    for g, members in groups.items():
        if isinstance(members, str):
            members = [members]
        if not isinstance(members, list | tuple) or not all(isinstance(m, str) for m in members):
            raise WorldFormatError(f"{where}: group '{g}' must be a list of class names.")
        out[str(g)] = tuple(members)
    return out


# --------------------------------------------------------------------- PGM
def pgm_bytes(image: NDArray[np.integer[Any]]) -> bytes:
    """A binary (P5) PGM of an (H, W) uint8 or uint16 image (16-bit samples big-endian)."""
    arr = np.asarray(image)
    if arr.ndim != 2 or arr.dtype not in (np.uint8, np.uint16):
        raise ValueError(
            f"A PGM image must be (H, W) uint8 or uint16; got {arr.shape} {arr.dtype}."
        )
    maxval = 255 if arr.dtype == np.uint8 else 65535
    header = f"P5\n{arr.shape[1]} {arr.shape[0]}\n{maxval}\n".encode("ascii")
    return header + np.ascontiguousarray(arr, dtype=">u2" if maxval > 255 else np.uint8).tobytes()


_PGM_TOKEN = re.compile(rb"\s*(?:#[^\n]*\n\s*)*(\S+)")


def parse_pgm(data: bytes, where: str = "PGM image") -> NDArray[np.uint8] | NDArray[np.uint16]:
    """(H, W) uint8 or uint16 samples of a binary (P5) PGM file; row 0 = top."""
    pos = 0
    tokens = []
    for _ in range(4):
        m = _PGM_TOKEN.match(data, pos)
        if m is None:
            raise WorldFormatError(f"{where} has an incomplete PGM header.")
        tokens.append(m.group(1))
        pos = m.end()
    if tokens[0] != b"P5":
        raise WorldFormatError(
            f"{where} is not a binary PGM (it starts with {tokens[0][:8]!r}; P5 is expected)."
        )
    try:
        width, height, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise WorldFormatError(f"{where} has a malformed PGM header {tokens[1:]!r}.") from None
    if not 0 < maxval < 65536:
        raise WorldFormatError(f"{where} has an invalid maximum grey value {maxval}.")
    _check_side((height, width), where)
    pos += 1  # the single whitespace byte that ends the header
    itemsize = 1 if maxval < 256 else 2
    need = width * height * itemsize
    body = data[pos : pos + need]
    if len(body) < need:
        raise WorldFormatError(
            f"{where} is truncated: {width} x {height} pixels need {need} bytes, found {len(body)}."
        )
    if itemsize == 1:
        return np.frombuffer(body, dtype=np.uint8).reshape(height, width).copy()
    return np.frombuffer(body, dtype=">u2").reshape(height, width).astype(np.uint16)


# --------------------------------------------------------------------- ROS bundle
def _slug(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_") or "class"


def save_ros_bundle(
    world: World, path_zip: str | os.PathLike[str], *, heights: str = "npy"
) -> Path:
    """Write ``world`` as a ROS bundle ``.zip``: ``scene.yaml``, one map_server mask per class.

    Parameters
    ----------
    heights
        ``"npy"`` (exact float32 rasters) or ``"pgm"`` (16-bit PGM with ``min``/``max``
        metres, about 1/65535 of the range in precision).
    """
    if heights not in ("npy", "pgm"):
        raise ValueError(f"heights must be 'npy' or 'pgm'; got {heights!r}.")
    path = Path(path_zip)
    path.write_bytes(ros_bundle_bytes(world, heights=heights))
    return path


def ros_bundle_bytes(world: World, *, heights: str = "npy") -> bytes:
    """The ROS bundle ``.zip`` of ``world`` as bytes (see :func:`save_ros_bundle`)."""
    ox, oy = world.origin
    layers: dict[str, str] = {}
    files: dict[str, bytes] = {}
    used: set[str] = set()
    for i, cls in enumerate(world.classes):
        slug = _slug(cls)
        while slug in used:
            slug += "_"
        used.add(slug)
        mask = np.where(world.labels == i, np.uint8(255), np.uint8(0))
        mask_yaml = {
            "image": f"{slug}.pgm",
            "resolution": world.resolution,
            "origin": [ox, oy, 0.0],
            "negate": 0,
            "occupied_thresh": _OCCUPIED_THRESH,
            "free_thresh": _FREE_THRESH,
            "mode": "trinary",
        }
        files[f"masks/{slug}.yaml"] = yaml.safe_dump(mask_yaml, sort_keys=False).encode()
        files[f"masks/{slug}.pgm"] = pgm_bytes(mask)
        layers[cls] = f"masks/{slug}.yaml"
    scene: dict[str, Any] = {
        "name": world.name,
        "resolution": world.resolution,
        "origin": [ox, oy],
        "groups": {k: list(v) for k, v in world.groups.items()},
        "lethal": list(world.lethal),
        "layers": layers,
    }
    if world.attribution:
        scene["attribution"] = world.attribution
    for key in ("elevation", "object_height"):
        arr = getattr(world, key)
        if heights == "npy":
            buf = io.BytesIO()
            np.save(buf, arr, allow_pickle=False)
            files[f"{key}.npy"] = buf.getvalue()
            scene[key] = f"{key}.npy"
        else:
            lo, hi = float(arr.min()), float(arr.max())
            span = hi - lo
            scaled = (
                np.zeros(arr.shape, np.uint16)
                if span == 0
                else np.rint((arr.astype(np.float64) - lo) / span * 65535).astype(np.uint16)
            )
            files[f"{key}.pgm"] = pgm_bytes(scaled)
            scene[key] = {"image": f"{key}.pgm", "min": lo, "max": hi}
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("scene.yaml", yaml.safe_dump(scene, sort_keys=False, allow_unicode=True))
        for name, blob in files.items():
            zf.writestr(name, blob)
    return buf.getvalue()


class _Bundle:
    """Reads members of a bundle zip by path relative to a YAML file, with size limits."""

    def __init__(self, zf: zipfile.ZipFile, where: str) -> None:
        self.zf = zf
        self.where = where
        self.names = {i.filename: i for i in zf.infolist() if not i.is_dir()}

    def read(self, name: str, limit: int, what: str) -> bytes:
        info = self.names.get(name)
        if info is None:
            raise WorldFormatError(
                f"{self.where} names {what} '{name}', but the bundle has no such file."
            )
        if info.file_size > limit:
            raise WorldFormatError(
                f"{self.where}: {what} '{name}' is {info.file_size} bytes, more than the {limit} allowed."
            )
        try:
            return self.zf.read(info)
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
            raise WorldFormatError(
                f"{self.where} is damaged or truncated: '{name}' cannot be read ({exc})."
            ) from None

    def yaml(self, name: str, what: str) -> Any:
        text = self.read(name, _MAX_YAML_BYTES, what)
        try:
            return yaml.safe_load(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            at = f" at line {mark.line + 1}" if mark is not None else ""
            raise WorldFormatError(f"{self.where}: '{name}' is not valid YAML{at}.") from None


def _join(base: str, rel: str) -> str:
    """``rel`` resolved against the folder of the member ``base`` (zip paths use '/')."""
    parts: list[str] = []
    for p in (PurePosixPath(base).parent / rel).parts:
        if p == "..":
            if parts:
                parts.pop()
        elif p not in (".", "/"):
            parts.append(p)
    return "/".join(parts)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise WorldFormatError(f"{where} must be a finite number; got {value!r}.")
    return float(value)


def load_ros_bundle(src: Source, *, name: str | None = None) -> World:
    """Read a ROS bundle ``.zip`` (see :func:`save_ros_bundle`) from a path or bytes.

    Raises
    ------
    WorldFormatError
        Not a zip, no ``scene.yaml``, bad YAML, a missing or malformed mask,
        masks of different sizes, masks that overlap or leave cells uncovered
        (naming the classes and a cell), or height rasters that do not fit.
    """
    data, fname = _read_source(src, "ROS bundle .zip")
    where = _where("The ROS bundle", fname)
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise WorldFormatError(f"{where} is not a readable .zip archive ({exc}).") from None
    with zf:
        bundle = _Bundle(zf, where)
        scenes = sorted(
            (n for n in bundle.names if PurePosixPath(n).name == "scene.yaml"),
            key=lambda n: n.count("/"),
        )
        if not scenes:
            raise WorldFormatError(f"{where} has no scene.yaml.")
        scene_name = scenes[0]
        scene = bundle.yaml(scene_name, "the scene file")
        if not isinstance(scene, Mapping):
            raise WorldFormatError(f"{where}: scene.yaml must be a mapping of fields.")
        sw = f"{where}: scene.yaml"
        for key in ("resolution", "origin", "layers"):
            if key not in scene:
                raise WorldFormatError(f"{sw} lacks the field '{key}'.")
        resolution = _number(scene["resolution"], f"{sw} 'resolution'")
        if resolution <= 0:
            raise WorldFormatError(
                f"{sw} 'resolution' must be a positive number of metres per cell; got {resolution}."
            )
        origin = scene["origin"]
        if not isinstance(origin, list) or len(origin) not in (2, 3):
            raise WorldFormatError(f"{sw} 'origin' must be [x, y] (or map_server's [x, y, yaw]).")
        ox, oy = (_number(v, f"{sw} 'origin'") for v in origin[:2])
        if len(origin) == 3 and _number(origin[2], f"{sw} 'origin' yaw") != 0:
            raise WorldFormatError(
                f"{sw} 'origin' has a non-zero yaw; rotated maps are not supported."
            )
        layers = scene["layers"]
        if not isinstance(layers, Mapping) or not layers:
            raise WorldFormatError(f"{sw} 'layers' must map each class name to its mask YAML.")
        if len(layers) > MAX_CLASSES:
            raise WorldFormatError(f"{sw} has {len(layers)} layers; at most {MAX_CLASSES} classes.")
        groups = _check_groups(scene.get("groups") or {}, f"{sw} 'groups'")
        lethal = scene.get("lethal") or []
        if not isinstance(lethal, list) or not all(isinstance(c, str) for c in lethal):
            raise WorldFormatError(f"{sw} 'lethal' must be a list of class names.")

        classes = tuple(str(c) for c in layers)
        labels: NDArray[np.uint8] | None = None
        covered: NDArray[np.bool_] | None = None
        pixel_limit = MAX_SIDE * MAX_SIDE * 2 + 1024
        for index, cls in enumerate(classes):
            mask_ref = layers[cls]
            if not isinstance(mask_ref, str):
                raise WorldFormatError(
                    f"{sw}: the layer of class '{cls}' must be a mask YAML path."
                )
            mask_name = _join(scene_name, mask_ref)
            meta = bundle.yaml(mask_name, f"the mask of class '{cls}'")
            mw = f"{where}: mask '{mask_name}' of class '{cls}'"
            if not isinstance(meta, Mapping) or "image" not in meta:
                raise WorldFormatError(f"{mw} must be a map_server YAML with an 'image' field.")
            if "resolution" in meta and not np.isclose(
                _number(meta["resolution"], f"{mw} 'resolution'"), resolution
            ):
                raise WorldFormatError(
                    f"{mw} has resolution {meta['resolution']} but the scene has {resolution}."
                )
            m_origin = meta.get("origin")
            if isinstance(m_origin, list) and len(m_origin) >= 2:
                mx, my = (_number(v, f"{mw} 'origin'") for v in m_origin[:2])
                if not (np.isclose(mx, ox) and np.isclose(my, oy)):
                    raise WorldFormatError(
                        f"{mw} has origin [{mx:g}, {my:g}] but the scene has [{ox:g}, {oy:g}]; "
                        "all masks must cover the same area."
                    )
            image_name = _join(mask_name, str(meta["image"]))
            pgm = parse_pgm(
                bundle.read(image_name, pixel_limit, f"the mask image of class '{cls}'"),
                f"{where}: mask image '{image_name}' of class '{cls}'",
            )
            negate = int(meta.get("negate", 0) or 0)
            maxval = 255 if pgm.dtype == np.uint8 else 65535
            present = (pgm < (maxval + 1) // 2) if negate else (pgm >= (maxval + 1) // 2)
            if labels is None or covered is None:
                labels = np.zeros(present.shape, np.uint8)
                covered = np.zeros(present.shape, bool)
                first_cls = cls
            elif present.shape != labels.shape:
                raise WorldFormatError(
                    f"{mw} is {present.shape[1]} x {present.shape[0]} cells but the mask of "
                    f"'{first_cls}' is {labels.shape[1]} x {labels.shape[0]}; all masks must agree."
                )
            clash = present & covered
            if clash.any():
                r, c = (int(v) for v in np.argwhere(clash)[0])
                other = classes[int(labels[r, c])]
                raise WorldFormatError(
                    f"{where}: the masks of '{other}' and '{cls}' overlap at cell (row {r}, col {c}) "
                    f"and {int(clash.sum()) - 1} other cell(s); each cell must be in exactly one mask."
                )
            labels[present] = index
            covered |= present
        assert labels is not None and covered is not None
        if not covered.all():
            r, c = (int(v) for v in np.argwhere(~covered)[0])
            raise WorldFormatError(
                f"{where}: no mask covers cell (row {r}, col {c}) nor {int((~covered).sum()) - 1} "
                "other cell(s); every cell must be in exactly one class's mask."
            )
        rasters = {
            key: _bundle_raster(bundle, scene_name, scene.get(key), key, labels.shape, sw)
            for key in ("elevation", "object_height")
        }
        scene_title = scene.get("name")
        attribution = str(scene.get("attribution") or "")
    return _build_world(
        where,
        classes=classes,
        labels=labels,
        elevation=rasters["elevation"],
        object_height=rasters["object_height"],
        groups=groups,
        lethal=tuple(lethal),
        resolution=resolution,
        origin=(ox, oy),
        name=name if name is not None else (str(scene_title) if scene_title else _stem(src)),
        attribution=attribution,
    )


def _bundle_raster(
    bundle: _Bundle, scene_name: str, ref: Any, key: str, shape: tuple[int, ...], sw: str
) -> NDArray[np.float32] | None:
    """The elevation or object-height raster named in scene.yaml, or None when absent."""
    if ref is None:
        return None
    limit = MAX_SIDE * MAX_SIDE * 8 + 4096
    if isinstance(ref, str) and ref.endswith(".npy"):
        blob = bundle.read(_join(scene_name, ref), limit, f"the {key} raster")
        try:
            arr = np.load(io.BytesIO(blob), allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise WorldFormatError(
                f"{sw}: the {key} raster '{ref}' is not a readable .npy ({exc})."
            ) from None
        if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "fiu":
            raise WorldFormatError(f"{sw}: the {key} raster '{ref}' must be a numeric array.")
    elif isinstance(ref, Mapping) and "image" in ref:
        lo = _number(ref.get("min"), f"{sw} '{key}' min")
        hi = _number(ref.get("max"), f"{sw} '{key}' max")
        if hi < lo:
            raise WorldFormatError(f"{sw} '{key}' has max {hi} below min {lo}.")
        img = parse_pgm(
            bundle.read(_join(scene_name, str(ref["image"])), limit, f"the {key} image"),
            f"{sw} '{key}' image",
        )
        maxval = 255.0 if img.dtype == np.uint8 else 65535.0
        arr = (lo + img.astype(np.float64) / maxval * (hi - lo)).astype(np.float32)
    else:
        raise WorldFormatError(
            f"{sw} '{key}' must be a .npy path or {{image: file.pgm, min: m, max: m}}."
        )
    if arr.shape != shape:
        raise WorldFormatError(
            f"{sw}: the {key} raster is {tuple(arr.shape)} but the masks are {tuple(shape)}."
        )
    return arr.astype(np.float32)


# --------------------------------------------------------------------- semantic image
def _hex(rgb: NDArray[np.uint8] | tuple[int, int, int]) -> str:
    r, g, b = (int(v) for v in rgb)
    return f"#{r:02x}{g:02x}{b:02x}"


def semantic_colours(classes: tuple[str, ...]) -> NDArray[np.uint8]:
    """(n_classes, 3) uint8 distinct colours: the map palette, nudged where two would coincide."""
    from backend.world.render import class_colours

    colours = class_colours(classes).copy()
    seen: set[tuple[int, int, int]] = set()
    for i in range(len(classes)):
        c = tuple(int(v) for v in colours[i])
        step = 0
        while c in seen:
            step += 1
            c = ((c[0] + 7 * step) % 256, (c[1] + 13 * step) % 256, (c[2] + 29 * step) % 256)
        seen.add(c)  # type: ignore[arg-type]
        colours[i] = c
    return colours


def save_semantic_image(
    world: World, png_path: str | os.PathLike[str], legend_path: str | os.PathLike[str]
) -> tuple[Path, Path]:
    """Write the labels as a colour PNG (one exact colour per class) and its legend JSON.

    The legend maps ``"#rrggbb"`` to the class name, in class order. Heights,
    groups, resolution and origin are not part of this format.
    """
    from backend.world.render import png_bytes

    colours = semantic_colours(world.classes)
    png_path, legend_path = Path(png_path), Path(legend_path)
    png_path.write_bytes(png_bytes(colours[world.labels]))
    legend = {_hex(colours[i]): cls for i, cls in enumerate(world.classes)}
    legend_path.write_text(json.dumps(legend, indent=2) + "\n", encoding="utf-8")
    return png_path, legend_path


def _parse_legend(legend: Source | Mapping[str, str]) -> dict[int, str]:
    """Legend -> {0xRRGGBB: class}, checked."""
    if isinstance(legend, Mapping):
        raw: Any = dict(legend)
        where = "The legend"
    else:
        data, fname = _read_source(legend, "legend JSON")
        where = _where("The legend", fname)
        try:
            raw = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise WorldFormatError(f"{where} is not valid JSON ({exc}).") from None
    if not isinstance(raw, Mapping) or not raw:
        raise WorldFormatError(f'{where} must be a JSON object {{"#rrggbb": "class name", ...}}.')
    out: dict[int, str] = {}
    names: set[str] = set()
    for key, cls in raw.items():
        m = re.fullmatch(r"#?([0-9a-fA-F]{6})", str(key).strip())
        if m is None or not isinstance(cls, str) or not cls:
            raise WorldFormatError(
                f'{where} has the entry {key!r}: {cls!r}; entries must be "#rrggbb": "class name".'
            )
        code = int(m.group(1), 16)
        if code in out:
            raise WorldFormatError(f"{where} lists the colour #{m.group(1).lower()} twice.")
        if cls in names:
            raise WorldFormatError(
                f"{where} gives class '{cls}' two colours; one colour per class."
            )
        out[code] = cls
        names.add(cls)
    if len(out) > MAX_CLASSES:
        raise WorldFormatError(f"{where} has {len(out)} classes; at most {MAX_CLASSES}.")
    return out


def load_semantic_image(
    png: Source,
    legend: Source | Mapping[str, str],
    *,
    resolution: float = 1.0,
    origin: tuple[float, float] = (0.0, 0.0),
    groups: Mapping[str, tuple[str, ...] | list[str]] | None = None,
    lethal: tuple[str, ...] | list[str] | None = None,
    elevation: NDArray[np.floating[Any]] | None = None,
    object_height: NDArray[np.floating[Any]] | None = None,
    tolerance: int = 0,
    name: str | None = None,
) -> World:
    """Read a semantic colour image and its legend into a world.

    Parameters
    ----------
    png, legend
        Paths or bytes; the legend may also be a ``{"#rrggbb": "class"}`` dict.
        Classes take the legend's order.
    groups, lethal
        Default: the default groups and lethal classes, restricted to the
        legend's classes (a group left with none is dropped).
    tolerance
        Largest per-channel difference at which a pixel colour is snapped to
        the nearest legend colour (0 = exact colours only, as a segmentation
        camera writes them; more for images that were resampled or compressed).

    Raises
    ------
    WorldFormatError
        An unreadable or oversized image, a bad legend, or a pixel colour the
        legend does not have (naming the colour and a cell).
    """
    table = _parse_legend(legend)
    classes = tuple(table.values())
    data, fname = _read_source(png, "semantic colour image")
    where = _where("The semantic image", fname)
    try:
        img = Image.open(io.BytesIO(data))
        _check_side((img.size[1], img.size[0]), where)
        img.load()
        rgb = np.asarray(img.convert("RGB"), dtype=np.uint8)
    except WorldFormatError:
        raise
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as exc:
        raise WorldFormatError(f"{where} is not a readable image ({exc}).") from None
    codes = (rgb[..., 0].astype(np.int32) << 16) | (rgb[..., 1].astype(np.int32) << 8) | rgb[..., 2]
    uniq, inverse = np.unique(codes.ravel(), return_inverse=True)
    legend_codes: NDArray[np.int64] = np.array(list(table), np.int64)
    to_class = np.full(uniq.size, -1, np.int64)
    order = np.argsort(legend_codes)
    sorted_codes = legend_codes[order]
    pos: NDArray[np.intp] = np.asarray(np.searchsorted(sorted_codes, uniq))
    pos = np.clip(pos, 0, legend_codes.size - 1)
    hit = sorted_codes[pos] == uniq
    to_class[hit] = order[pos[hit]]
    if tolerance > 0 and not hit.all():
        miss = np.flatnonzero(~hit)
        if miss.size > 65536:
            raise WorldFormatError(
                f"{where} has {miss.size} colours not in the legend; is it a semantic image?"
            )
        lc = np.stack([(legend_codes >> s) & 255 for s in (16, 8, 0)], axis=1)
        uc = np.stack([(uniq[miss] >> s) & 255 for s in (16, 8, 0)], axis=1)
        dist = np.abs(uc[:, None, :] - lc[None, :, :]).max(axis=2)
        best = dist.argmin(axis=1)
        ok = dist[np.arange(miss.size), best] <= tolerance
        to_class[miss[ok]] = best[ok]
    if (to_class < 0).any():
        bad = int(np.flatnonzero(to_class < 0)[0])
        cell = np.argwhere(codes == uniq[bad])[0]
        n_bad = int(np.isin(inverse, np.flatnonzero(to_class < 0)).sum())
        raise WorldFormatError(
            f"{where} has the colour #{int(uniq[bad]):06x} at cell (row {cell[0]}, col {cell[1]}), "
            f"which the legend does not list ({n_bad} such cell(s) in all); add it to the legend"
            + (" or raise the tolerance." if tolerance == 0 else ".")
        )
    labels = to_class[inverse].reshape(codes.shape).astype(np.uint8)
    known = set(classes)
    if groups is None:
        groups = {
            g: tuple(m for m in members if m in known)
            for g, members in DEFAULT_GROUPS.items()
            if any(m in known for m in members)
        }
    if lethal is None:
        lethal = tuple(c for c in DEFAULT_LETHAL if c in known)
    return _build_world(
        where,
        classes=classes,
        labels=labels,
        elevation=elevation,
        object_height=object_height,
        groups={k: tuple(v) for k, v in groups.items()},
        lethal=tuple(lethal),
        resolution=resolution,
        origin=origin,
        name=name if name is not None else _stem(png),
    )


# --------------------------------------------------------------------- dispatch
def load_world(
    path: str | os.PathLike[str], legend: Source | Mapping[str, str] | None = None, **kwargs: Any
) -> World:
    """Read a world file of any supported kind, chosen by its suffix.

    ``.npz`` -> :func:`load_npz`; ``.zip`` -> :func:`load_ros_bundle`;
    ``.png`` -> :func:`load_semantic_image`, which needs ``legend``.
    """
    suffix = Path(os.fspath(path)).suffix.lower()
    if suffix == ".npz":
        return load_npz(path, **kwargs)
    if suffix == ".zip":
        return load_ros_bundle(path, **kwargs)
    if suffix == ".png":
        if legend is None:
            raise WorldFormatError(
                f"The semantic image '{Path(path).name}' needs its legend JSON (colour -> class); pass legend=."
            )
        return load_semantic_image(path, legend, **kwargs)
    raise WorldFormatError(
        f"'{Path(path).name}' has an unknown suffix '{suffix}'; expected .npz, .zip (ROS bundle) or .png (with a legend)."
    )
