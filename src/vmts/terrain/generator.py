"""Seeded generation of the tile grid: one heightfield and a list of boxes per tile.

A tile is described in its own frame: x, y in [-L/2, L/2] (L = tile side), its ground is the
surface of vertex heights ``vertices_m`` [V, V] (row = y index, column = x index, V = L/res + 1)
triangulated as MuJoCo triangulates a heightfield, raised by axis-aligned ``boxes`` (stairs,
obstacles) whose edges lie on the ``box_res_m`` grid.

How MuJoCo represents that ground is chosen per tile for speed (``Tile.ground``): piecewise-flat
tiles (plane, stairs, obstacles) stand on a floor plane (the cheapest contact), slopes on a
coarse 0.5 m heightfield (their faces are planar), rough tiles on a ``rough_res_m`` (0.2 m)
heightfield; either surface resampled on the query grid is exact. Each heightfield spans just its
tile's height range (``Tile.hfield_z_m``), so robot parts above the ground are culled before the
per-cell tests. Around the tile the ground is flat at z = 0 (``Tile.surround``), and every tile's
rim is at z = 0, so tiles need no neighbours. This one description feeds the MuJoCo model, the
exact height query and the triangle mesh of the depth camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vmts.terrain.config import TERRAIN_TYPES, TerrainCfg, validate_terrain_cfg


@dataclass
class Tile:
    """One sub-terrain."""

    type_index: int
    """Index into ``TERRAIN_TYPES``."""
    level: int
    """Row (difficulty level)."""
    vertices_m: np.ndarray
    """[V, V] heightfield vertex heights (m); [j, i] is at x = -L/2 + i res, y = -L/2 + j res."""
    boxes: np.ndarray
    """[K, 6] boxes: centre x, y, z and half sizes x, y, z (m), tile frame."""
    ground: str = "box"
    """MuJoCo ground of the tile: "fine" (the ``rough_res_m`` heightfield), "coarse" (the 0.5 m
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

    @property
    def type_name(self) -> str:
        """The tile's type."""
        return TERRAIN_TYPES[self.type_index]


def column_types(cfg: TerrainCfg) -> list[int]:
    """Type index of each column: columns are split by the normalised proportions (legged_gym)."""
    shares = np.array([cfg.proportions.get(t, 0.0) for t in TERRAIN_TYPES], dtype=np.float64)
    cum = np.cumsum(shares / shares.sum())
    types = []
    for c in range(cfg.num_cols):
        choice = (c + 0.5) / cfg.num_cols
        types.append(int(np.searchsorted(cum, choice, side="right")))
    return [min(t, len(TERRAIN_TYPES) - 1) for t in types]


def generate_tiles(cfg: TerrainCfg) -> list[Tile]:
    """All tiles, row-major (index = level * num_cols + column). Same cfg and seed -> same tiles."""
    validate_terrain_cfg(cfg)
    rng = np.random.default_rng(cfg.seed)
    types = column_types(cfg)
    tiles = []
    for level in range(cfg.num_levels):
        d = cfg.difficulty(level)
        for col in range(cfg.num_cols):
            tiles.append(make_tile(cfg, types[col], level, d, rng))
    return tiles


def _grid(cfg: TerrainCfg, res: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    n = int(round(cfg.tile_size_m / (res or cfg.horizontal_res_m))) + 1
    c = np.linspace(-cfg.tile_size_m / 2, cfg.tile_size_m / 2, n)
    return np.meshgrid(c, c)  # x varies along columns, y along rows


def make_tile(cfg: TerrainCfg, type_index: int, level: int, d: float, rng: np.random.Generator) -> Tile:
    """Build one tile of a type at difficulty d."""
    name = TERRAIN_TYPES[type_index]
    x, y = _grid(cfg)
    half = cfg.tile_size_m / 2
    boxes = np.zeros((0, 6))
    p = cfg.platform_half_m
    if name in ("slope_up", "slope_down"):
        cx, cy = _grid(cfg, COARSE_RES_M)
        outer = half - 0.5
        rise = cfg.max_slope * d * (outer - np.clip(np.maximum(np.abs(cx), np.abs(cy)), p, outer))
        up = name == "slope_up"
        return _hfield_tile(cfg, type_index, level, -rise if up else rise, x, y, "coarse", "frame" if up else "floor")
    if name == "rough":
        amp = cfg.rough_min_m + (cfg.rough_max_m - cfg.rough_min_m) * d
        rx, ry = _grid(cfg, cfg.rough_res_m)
        fade = np.clip((half - np.maximum(np.abs(rx), np.abs(ry))) / 0.5, 0.0, 1.0)
        noise = rng.uniform(-amp, amp, size=rx.shape) * fade
        return _hfield_tile(cfg, type_index, level, noise, x, y, "fine", "frame")
    floor = 0.0
    groups = None
    if name in ("stairs_up", "stairs_down"):
        floor, boxes = _stairs(cfg, d, up=name == "stairs_up")
        if name == "stairs_up":
            groups = np.arange(len(boxes)) % 4  # the side of each ring's box (see _ring)
    elif name == "obstacles":
        boxes, groups = _obstacles(cfg, d, rng)
    surround = "frame" if name == "stairs_up" else "floor"
    verts = np.full_like(x, floor)
    return Tile(type_index, level, verts, boxes, "box", floor_m=floor, box_groups=groups, surround=surround)


COARSE_RES_M = 0.5
"""Vertex spacing of the coarse heightfield used by slope tiles."""
MIN_Z_RANGE_M = 0.01
"""Smallest height range of a heightfield (a flat one still needs a positive range)."""


def _hfield_tile(
    cfg: TerrainCfg,
    type_index: int,
    level: int,
    heights_m: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    ground: str,
    surround: str,
) -> Tile:
    """A tile whose ground is a heightfield of vertex heights ``heights_m`` (quantized as MuJoCo stores them).

    ``x``, ``y`` are the query grid (``_grid(cfg)``) on which the surface is resampled exactly.
    """
    low = float(heights_m.min())
    z = (low, max(float(heights_m.max()) - low, MIN_Z_RANGE_M))
    hverts = quantize(heights_m, z)
    verts = resample_triangulated(hverts, cfg.tile_size_m, x, y)
    empty = np.zeros((0, 6))
    return Tile(type_index, level, verts, empty, ground, hfield_vertices_m=hverts, hfield_z_m=z, surround=surround)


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


def _stairs(cfg: TerrainCfg, d: float, up: bool) -> tuple[float, np.ndarray]:
    """Concentric square steps; ``up``: a pit (floor at -n h) whose rings rise outwards to 0."""
    h = cfg.step_min_m + (cfg.step_max_m - cfg.step_min_m) * d
    w, p, half = cfg.step_width_m, cfg.platform_half_m, cfg.tile_size_m / 2
    n = int((half - 0.5 - p) // w)
    boxes = []
    if up:
        floor = -n * h
        for j in range(1, n + 1):  # ring j: between squares p + (j-1) w and p + j w (last: tile edge)
            inner = p + (j - 1) * w
            outer = half if j == n else p + j * w
            boxes += _ring(inner, outer, top=floor + j * h, bottom=floor - 0.1)
        return floor, np.array(boxes)
    for j in range(1, n + 1):  # slab j: square p + (n - j) w, top j h, stacked
        a = p + (n - j) * w
        boxes.append([0.0, 0.0, 0.5 * (j * h - 0.1), a, a, 0.5 * (j * h + 0.1)])
    return 0.0, np.array(boxes)


def _ring(inner: float, outer: float, top: float, bottom: float) -> list[list[float]]:
    """Four boxes covering the square annulus inner < max(|x|, |y|) < outer."""
    cz, hz = 0.5 * (top + bottom), 0.5 * (top - bottom)
    mid, t = 0.5 * (inner + outer), 0.5 * (outer - inner)
    return [
        [0.0, mid, cz, outer, t, hz],
        [0.0, -mid, cz, outer, t, hz],
        [mid, 0.0, cz, t, inner, hz],
        [-mid, 0.0, cz, t, inner, hz],
    ]


def _obstacles(cfg: TerrainCfg, d: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random boxes on the box grid, clear of the central platform, and the side of the tile of each.

    The boxes are spread evenly over the four sides of the tile (+y, -y, +x, -x of the centre, by
    the larger coordinate of the box centre), so every obstacle tile has the same number per side.
    """
    res, half, p = cfg.box_res_m, cfg.tile_size_m / 2, cfg.platform_half_m
    top = 0.05 + (cfg.obstacle_max_m - 0.05) * d
    boxes, sides = [], []
    for k in range(cfg.num_obstacles):
        side = k % 4
        while True:
            hx, hy = (rng.integers(4, 11, size=2) * res).tolist()  # half sizes 0.2 .. 0.5 m
            reach = half - 0.5 - np.array([hx, hy])  # boxes stay 0.5 m inside the tile edge
            cx, cy = (np.round(rng.uniform(-reach, reach) / res) * res).tolist()
            if (abs(cx) >= p + hx or abs(cy) >= p + hy) and _side(cx, cy) == side:
                break
        hz = 0.5 * (rng.uniform(0.5, 1.0) * top + 0.1)
        boxes.append([cx, cy, hz - 0.1, hx, hy, hz])
        sides.append(side)
    return np.array(boxes), np.array(sides)


def _side(x: float, y: float) -> int:
    """Side of the tile a point lies on: 0 (+y), 1 (-y), 2 (+x), 3 (-x), as the boxes of ``_ring``."""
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
