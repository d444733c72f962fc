"""Triangle meshes of the tiles, for ray casting (the depth camera).

The mesh of a tile is exactly the ground of an env's MuJoCo world: its floor or heightfield
triangulated as MuJoCo does (diagonal from vertex (i, j) to (i + 1, j + 1)), the six faces of every
box, and the four boxes of flat ground framing the tile.
"""

from __future__ import annotations

import numpy as np

from vmts.terrain.tile import Tile, frame_boxes

_BOX_FACES = np.array(
    [
        [0, 2, 1],
        [1, 2, 3],  # -z
        [4, 5, 6],
        [5, 7, 6],  # +z
        [0, 1, 4],
        [1, 5, 4],  # -y
        [2, 6, 3],
        [3, 6, 7],  # +y
        [0, 4, 2],
        [2, 4, 6],  # -x
        [1, 3, 5],
        [3, 7, 5],  # +x
    ],
    dtype=np.int32,
)


def box_triangles(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices [8K, 3] and faces [12K, 3] of K boxes given as (centre, half sizes) rows."""
    if len(boxes) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32)
    signs = np.array([[sx, sy, sz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)], dtype=np.float64)
    verts = boxes[:, None, :3] + signs[None] * boxes[:, None, 3:]
    faces = _BOX_FACES[None] + 8 * np.arange(len(boxes), dtype=np.int32)[:, None, None]
    return verts.reshape(-1, 3), faces.reshape(-1, 3)


def grid_triangles(heights_m: np.ndarray, size_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a [V, V] heightfield triangulated as MuJoCo does (diagonal (i, j)-(i+1, j+1))."""
    n = heights_m.shape[0]
    c = np.linspace(-size_m / 2, size_m / 2, n)
    gx, gy = np.meshgrid(c, c)  # [j, i] -> x = c[i], y = c[j]
    verts = np.stack([gx, gy, heights_m], axis=-1).reshape(-1, 3)
    j, i = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    v00 = (j * n + i).ravel()
    v10, v01, v11 = v00 + 1, v00 + n, v00 + n + 1  # +x, +y, +x+y
    faces = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)]).astype(np.int32)
    return verts, faces


def tile_mesh(tile: Tile, tile_size_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices [V, 3] (float32, m) and triangles [F, 3] (int32) of a tile's world.

    The ground uses as few triangles as are exact: 2 for a floor, the heightfield's own grid for
    slopes (0.5 m) and rough ground (0.2 m). Fewer triangles make a shallower BVH and faster rays.
    """
    if tile.hfield_vertices_m is None:
        ground = grid_triangles(np.full((2, 2), tile.floor_m), tile_size_m)
    else:
        ground = grid_triangles(tile.hfield_vertices_m, tile_size_m)
    bv, bf = box_triangles(np.concatenate([tile.boxes.reshape(-1, 6), frame_boxes(tile_size_m)]))
    verts = np.concatenate([ground[0], bv]).astype(np.float32)
    faces = np.concatenate([ground[1], bf + len(ground[0])]).astype(np.int32)
    return verts, faces
