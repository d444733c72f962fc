"""One tile of the terrain grid, and the geometry its types build it from.

A tile is described in its own frame: x, y in [-L/2, L/2] (L = tile side), its ground is the
surface of vertex heights ``vertices_m`` [V, V] (row = y index, column = x index, V = L/res + 1)
triangulated as MuJoCo triangulates a heightfield, raised by axis-aligned ``boxes`` (stairs,
obstacles) whose edges lie on the ``box_res_m`` grid.

How MuJoCo represents that ground is chosen per tile for speed (``Tile.ground``): piecewise-flat
tiles (plane, stairs, obstacles) stand on a floor plane (the cheapest contact), slopes on a
coarse 0.5 m heightfield (their faces are planar), rough tiles on their own (0.2 m)
heightfield; either surface resampled on the query grid is exact. Each heightfield spans just its
tile's height range (``Tile.hfield_z_m``), so robot parts above the ground are culled before the
per-cell tests. Around the tile the ground is flat at z = 0 (``Tile.surround``), and every tile's
rim is at z = 0, so tiles need no neighbours. This one description feeds the MuJoCo model, the
exact height query and the triangle mesh of the depth camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Tile:
    """One sub-terrain."""

    vertices_m: np.ndarray
    """[V, V] heightfield vertex heights (m); [j, i] is at x = -L/2 + i res, y = -L/2 + j res."""
    boxes: np.ndarray
    """[K, 6] boxes: centre x, y, z and half sizes x, y, z (m), tile frame."""
    ground: str = "box"
    """MuJoCo ground of the tile: "fine" (the rough type's ``res_m`` heightfield), "coarse" (the 0.5 m
    heightfield) or "box" (a floor plane at ``floor_m``, raised by the boxes)."""
    hfield_vertices_m: np.ndarray | None = None
    """[Vh, Vh] vertex heights of the tile's heightfield at its own spacing ("fine", "coarse")."""
    hfield_z_m: tuple[float, float] = (0.0, 1.0)
    """Lowest height and height range (m) of the heightfield: MuJoCo stores (h - low) / range."""
    box_groups: np.ndarray | None = None
    """[K] int, the static body of each box in MuJoCo (default: all in one). A group's boxes lie on
    one side of the tile, so the engine skips a whole group away from the robot by its bounding box
    (a ring of stairs as one body would have a bounding box around the robot wherever it stands)."""
    surround: str = "floor"
    """The flat ground at z = 0 around the tile: "floor" (an infinite plane at z = 0, where the
    tile's ground never goes below 0) or "frame" (four boxes around the tile, for pits and dips)."""
    floor_m: float = 0.0
    """Height of the floor plane (``ground == "box"``)."""
    type_index: int = -1
    """Index into ``TERRAIN_TYPES`` (set by ``make_tile``; -1 for a tile outside a world)."""
    type_name: str = ""
    """The tile's type, ``TERRAIN_TYPES[type_index]``."""
    level: int = -1
    """Row (difficulty level)."""


def grid(tile_size_m: float, res_m: float) -> tuple[np.ndarray, np.ndarray]:
    """[V, V] x and y (m) of a tile's vertices at spacing ``res_m`` (x varies along columns, y along rows)."""
    n = int(round(tile_size_m / res_m)) + 1
    c = np.linspace(-tile_size_m / 2, tile_size_m / 2, n)
    return np.meshgrid(c, c)


COARSE_RES_M = 0.5
"""Vertex spacing of the coarse heightfield used by slope tiles."""
MIN_Z_RANGE_M = 0.01
"""Smallest height range of a heightfield (a flat one still needs a positive range)."""


def hfield_tile(
    heights_m: np.ndarray, tile_size_m: float, x: np.ndarray, y: np.ndarray, ground: str, surround: str
) -> Tile:
    """A tile whose ground is a heightfield of vertex heights ``heights_m`` (quantized as MuJoCo stores them).

    ``x``, ``y`` are the query grid (:func:`grid`) on which the surface is resampled exactly.
    """
    low = float(heights_m.min())
    z = (low, max(float(heights_m.max()) - low, MIN_Z_RANGE_M))
    hverts = quantize(heights_m, z)
    verts = resample_triangulated(hverts, tile_size_m, x, y)
    return Tile(verts, np.zeros((0, 6)), ground, hfield_vertices_m=hverts, hfield_z_m=z, surround=surround)


def quantize(heights_m: np.ndarray, z_m: tuple[float, float]) -> np.ndarray:
    """Heights exactly as MuJoCo stores them: float32 data (h - low) / range, ``z_m`` = (low, range)."""
    return z_m[0] + hfield_data(heights_m, z_m).reshape(heights_m.shape).astype(np.float64) * z_m[1]


def hfield_data(heights_m: np.ndarray, z_m: tuple[float, float]) -> np.ndarray:
    """Flattened float32 MuJoCo heightfield data of [V, V] heights (row = y), ``z_m`` = (low, range)."""
    return ((heights_m - z_m[0]) / z_m[1]).astype(np.float32).ravel()


def resample_triangulated(vertices_m: np.ndarray, size_m: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Heights of MuJoCo's triangulation of a [V, V] heightfield of side ``size_m`` at points x, y."""
    cells = vertices_m.shape[0] - 1
    u = (x + size_m / 2) / size_m * cells
    v = (y + size_m / 2) / size_m * cells
    i0 = np.clip(np.floor(u), 0, cells - 1).astype(int)
    j0 = np.clip(np.floor(v), 0, cells - 1).astype(int)
    fu, fv = u - i0, v - j0
    h00, h10 = vertices_m[j0, i0], vertices_m[j0, i0 + 1]
    h01, h11 = vertices_m[j0 + 1, i0], vertices_m[j0 + 1, i0 + 1]
    lower = h00 + fu * (h10 - h00) + fv * (h11 - h10)
    upper = h00 + fv * (h01 - h00) + fu * (h11 - h01)
    return np.where(fu >= fv, lower, upper)


def ring(inner: float, outer: float, top: float, bottom: float) -> list[list[float]]:
    """Four boxes covering the square annulus inner < max(|x|, |y|) < outer."""
    cz, hz = 0.5 * (top + bottom), 0.5 * (top - bottom)
    mid, t = 0.5 * (inner + outer), 0.5 * (outer - inner)
    return [
        [0.0, mid, cz, outer, t, hz],
        [0.0, -mid, cz, outer, t, hz],
        [mid, 0.0, cz, t, inner, hz],
        [-mid, 0.0, cz, t, inner, hz],
    ]


def side_of(x: float, y: float) -> int:
    """Side of the tile a point lies on: 0 (+y), 1 (-y), 2 (+x), 3 (-x), as the boxes of :func:`ring`."""
    if abs(y) >= abs(x):
        return 0 if y > 0 else 1
    return 2 if x > 0 else 3


GROUND_HALF_M = 50.0
"""The flat ground around a tile reaches this far from the centre."""


def frame_boxes(tile_size_m: float) -> np.ndarray:
    """[4, 6] the flat ground around a tile (top at z = 0) as (centre, half sizes) rows."""
    half = tile_size_m / 2
    w = 0.5 * (GROUND_HALF_M - half)
    c = half + w
    return np.array(
        [
            [0, c, -0.5, GROUND_HALF_M, w, 0.5],
            [0, -c, -0.5, GROUND_HALF_M, w, 0.5],
            [c, 0, -0.5, w, half, 0.5],
            [-c, 0, -0.5, w, half, 0.5],
        ],
        dtype=np.float64,
    )
