"""The ground of a 3D scene: a decimated heightmap mesh coloured per vertex.

A world of 1280 x 1280 cells would make a mesh of 3.3 million triangles, far
more than a browser needs to show the lie of the land, so the mesh samples the
grid every ``step`` cells (at most ``max_side`` vertices a side) and each
vertex takes the *mean* colour and elevation of the cells around it, so narrow
features (roads, walls, shores) blend in instead of flickering in and out.

Scene coordinates are metres like the map frame, moved so that the middle of
the map is at x = y = 0 and the lowest ground at z = 0 (:class:`SceneFrame`):
viser works in float32, and map frames in UTM have coordinates of 10^5..10^6 m,
where float32 steps are centimetres to decimetres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray
from trimesh.visual import TextureVisuals
from trimesh.visual.material import PBRMaterial

from backend.world import World

MAX_SIDE = 256
"""Default largest number of terrain vertices along a side (256 x 256 = 65 536 vertices)."""


@dataclass(frozen=True)
class SceneFrame:
    """The translation from the map frame (metres) to a scene's coordinates.

    Examples
    --------
    >>> f = SceneFrame(centre=(100.0, 50.0), base=2.0)
    >>> f.to_scene([[101.0, 49.0]], [3.0]).tolist()
    [[1.0, -1.0, 1.0]]
    """

    centre: tuple[float, float]
    """(x, y) in metres of the map point put at the scene's origin."""
    base: float
    """Map elevation in metres put at z = 0."""

    @classmethod
    def of(cls, world: World) -> SceneFrame:
        """The frame centred on ``world``'s grid with its lowest ground at z = 0."""
        x_min, x_max, y_min, y_max = world.grid.extent
        return cls(
            centre=((x_min + x_max) / 2.0, (y_min + y_max) / 2.0),
            base=float(world.elevation.min()),
        )

    def to_scene(self, points: ArrayLike, z: ArrayLike) -> NDArray[np.float64]:
        """(N, 2) map [x, y] and (N,) map elevation -> (N, 3) scene [x, y, z]."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        zz = np.broadcast_to(np.asarray(z, dtype=np.float64), (p.shape[0],))
        return np.column_stack([p[:, 0] - self.centre[0], p[:, 1] - self.centre[1], zz - self.base])


def decimation(length: int, max_side: int = MAX_SIDE) -> NDArray[np.int64]:
    """The cell indices along one axis that become terrain vertices.

    Every ``ceil(length / max_side)``-th index from 0, plus the last one so the
    mesh reaches the edge of the map; at most ``max_side + 1`` indices.

    Examples
    --------
    >>> decimation(5, max_side=8).tolist()
    [0, 1, 2, 3, 4]
    >>> decimation(10, max_side=4).tolist()
    [0, 3, 6, 9]
    """
    if max_side < 2:
        raise ValueError(
            f"A terrain mesh needs at least 2 vertices a side; got max_side={max_side}."
        )
    step = max(1, math.ceil(length / max_side))
    idx = np.arange(0, length, step, dtype=np.int64)
    if idx[-1] != length - 1:
        idx = np.append(idx, length - 1)
    return idx


def block_mean(
    values: ArrayLike, rows: NDArray[np.int64], cols: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Mean of ``values`` over the block of cells nearest each sampled (row, col).

    Parameters
    ----------
    values : (H, W) or (H, W, C) array
    rows, cols : (R,), (C,) increasing indices from :func:`decimation`

    Returns
    -------
    (R, C) or (R, C, C') float64: each vertex's block is bounded half-way to its
    neighbouring vertices, so the blocks tile the grid.
    """
    v = np.asarray(values)

    def starts(idx: NDArray[np.int64]) -> NDArray[np.int64]:
        # Block i spans [midpoint(i-1, i), midpoint(i, i+1)).
        mid = (idx[:-1] + idx[1:] + 1) // 2
        return np.concatenate([[0], mid]).astype(np.int64)

    rs, cs = starts(rows), starts(cols)
    # Accumulating in float64 straight from the input avoids a float64 copy of the whole grid.
    sums = np.add.reduceat(np.add.reduceat(v, rs, axis=0, dtype=np.float64), cs, axis=1)
    n_r = np.diff(np.append(rs, v.shape[0]))
    n_c = np.diff(np.append(cs, v.shape[1]))
    counts = np.outer(n_r, n_c)
    if v.ndim == 3:
        counts = counts[:, :, None]
    return sums / counts


def ground_height(world: World, points: ArrayLike) -> NDArray[np.float64]:
    """(N,) elevation in metres of the cells under (N, 2) map points (clamped to the map)."""
    cells = world.grid.points_to_cells(points)
    r = np.clip(cells[:, 0], 0, world.height - 1)
    c = np.clip(cells[:, 1], 0, world.width - 1)
    return world.elevation[r, c].astype(np.float64)


def terrain_mesh(
    world: World,
    colors: NDArray[np.uint8],
    frame: SceneFrame,
    *,
    max_side: int = MAX_SIDE,
) -> trimesh.Trimesh:
    """The ground as a triangle mesh in scene coordinates, one colour per vertex.

    Parameters
    ----------
    world : the terrain; its ``elevation`` gives the heights.
    colors : (H, W, 3) uint8 colour per cell, e.g. ``render_map(world)``, or a
        visibility or costmap image to drape over the ground.
    frame : the scene frame (see :meth:`SceneFrame.of`).
    max_side : at most this many (+1) vertices along each side.

    Returns
    -------
    A ``trimesh.Trimesh`` with R x C vertices (R, C <= max_side + 1),
    2 (R - 1)(C - 1) triangles facing +z, RGBA vertex colours (``visual.vertex_attributes
    ["color"]``), a non-metallic material and smooth normals.
    """
    colors = np.asarray(colors)
    if colors.shape != (*world.shape, 3):
        raise ValueError(
            f"The terrain colours have shape {colors.shape} but the world is "
            f"{world.height} x {world.width}; pass an (H, W, 3) image of the same world."
        )
    if world.height < 2 or world.width < 2:
        raise ValueError(
            f"A terrain mesh needs at least 2 x 2 cells; the world is {world.height} x {world.width}."
        )
    rows = decimation(world.height, max_side)
    cols = decimation(world.width, max_side)
    n_r, n_c = len(rows), len(cols)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    x, y = world.grid.cell_to_world(rr.ravel(), cc.ravel())
    z_grid = block_mean(world.elevation, rows, cols)
    vertices = frame.to_scene(np.column_stack([x, y]), z_grid.ravel())

    rgb = np.clip(np.rint(block_mean(colors, rows, cols)), 0, 255).astype(np.uint8).reshape(-1, 3)
    rgba = np.concatenate([rgb, np.full((rgb.shape[0], 1), 255, np.uint8)], axis=1)

    # Two triangles per quad. Row index grows southwards (y falls), so the
    # counter-clockwise order seen from above (+z) is top-left, bottom-left, top-right.
    idx = np.arange(n_r * n_c, dtype=np.int64).reshape(n_r, n_c)
    tl, tr = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    bl, br = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.column_stack([tl, bl, tr]), np.column_stack([tr, bl, br])])
    # glTF's default material is a metal, which shows nothing but reflections of
    # an environment map; the ground is a rough dielectric lit by the scene's lights.
    visual = TextureVisuals(material=PBRMaterial(metallicFactor=0.0, roughnessFactor=1.0))
    visual.vertex_attributes["color"] = rgba
    # Normals of the height field from its gradient (exact for a grid, and far cheaper
    # than trimesh's angle-weighted face sums); the GLB carries them for smooth shading.
    xs, ys = vertices[:n_c, 0], vertices[::n_c, 1]
    dz_dy, dz_dx = np.gradient(z_grid, ys, xs)
    normals = np.dstack([-dz_dx, -dz_dy, np.ones_like(z_grid)]).reshape(-1, 3)
    mesh = trimesh.Trimesh(
        vertices=vertices,
        faces=faces,
        vertex_normals=normals / np.linalg.norm(normals, axis=1, keepdims=True),
        visual=visual,
        process=False,
        validate=False,
    )
    return mesh
