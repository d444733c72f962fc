"""Terrain components: the ground the robots walk on, its heights, categories and curriculum."""

from __future__ import annotations

import torch

from vmts.terrain.config import TERRAIN_TYPES, TerrainCfg, validate_terrain_cfg
from vmts.terrain.flat import FlatTerrain
from vmts.terrain.tiles import TileTerrain


def make_terrain(
    cfg: TerrainCfg, num_envs: int, device: torch.device | str, generator: torch.Generator
) -> FlatTerrain | TileTerrain:
    """Build the terrain component a config names."""
    validate_terrain_cfg(cfg)
    if cfg.kind == "flat":
        return FlatTerrain(num_envs, device)
    return TileTerrain(cfg, num_envs, device, generator)


__all__ = [
    "TERRAIN_TYPES",
    "FlatTerrain",
    "TerrainCfg",
    "TileTerrain",
    "make_terrain",
    "validate_terrain_cfg",
]
