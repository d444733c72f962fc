"""Seeded generation of the tile grid: columns assigned to types by proportion, rows by difficulty.

Each tile is built by its type's config (``vmts.terrain.tile_types``), in one random stream seeded
by ``TerrainCfg.seed`` and drawn in row-major order, so the same config gives the same world.
"""

from __future__ import annotations

import numpy as np

from vmts.terrain.config import TERRAIN_TYPES, TerrainCfg, validate_terrain_cfg
from vmts.terrain.tile import Tile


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


def make_tile(cfg: TerrainCfg, type_index: int, level: int, d: float, rng: np.random.Generator) -> Tile:
    """One tile of type ``TERRAIN_TYPES[type_index]`` at difficulty ``d``, built by its type's config."""
    name = TERRAIN_TYPES[type_index]
    tile = cfg.types.of(name).make(cfg, d, rng)
    tile.type_index, tile.type_name, tile.level = type_index, name, level
    return tile
