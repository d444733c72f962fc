"""``vmts terrain``: a PNG of the generated world so a user can see what the robot will meet.

Left: the whole grid from above (rows = levels, columns = types), heights in colour, each column
labelled with its type and each row with its level and difficulty. Right: a perspective view of
one tile per type at the chosen level.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
import torch

from vmts.errors import ConfigError
from vmts.outputs import atomic_write, check_output
from vmts.terrain.config import TERRAIN_TYPES, TerrainCfg, validate_terrain_cfg
from vmts.terrain.generator import column_types
from vmts.terrain.tiles import TileTerrain

if TYPE_CHECKING:
    from mpl_toolkits.mplot3d import Axes3D


def _curriculum_cfg() -> TerrainCfg:
    return TerrainCfg(kind="curriculum")


@dataclass
class TerrainPictureCfg:
    """``vmts terrain``: draw the world of a terrain config."""

    terrain: TerrainCfg = field(default_factory=_curriculum_cfg)
    output: str = "logs/terrain.png"
    """PNG to write."""
    resolution_m: float = 0.05
    """Sampling of the top-down height image."""
    perspective_level: int = -1
    """Level of the tiles in the perspective view (-1 = top level)."""


def tile_height_image(terrain: TileTerrain, tile_id: int, res: float) -> np.ndarray:
    """[M, M] heights of one tile sampled at ``res`` (row = y, column = x)."""
    half = terrain.cfg.tile_size_m / 2
    c = torch.arange(-half + res / 2, half, res)
    gy, gx = torch.meshgrid(c, c, indexing="ij")
    xy = torch.stack([gx, gy], dim=-1).reshape(1, -1, 2)
    h = terrain.heights(torch.tensor([tile_id]), xy)
    return h.reshape(len(c), len(c)).numpy()


def draw_world(cfg: TerrainPictureCfg) -> Path:
    """Render the picture; returns its path.

    Raises:
        ConfigError: a bad terrain config, resolution, level or output path (named), before any work.
    """
    tc = cfg.terrain
    if tc.kind != "curriculum":
        raise ConfigError(f"--terrain.kind {tc.kind!r}: vmts terrain draws the tile grid, expected 'curriculum'")
    validate_terrain_cfg(tc)
    if not 0.01 <= cfg.resolution_m <= tc.tile_size_m / 4:
        raise ConfigError(
            f"--resolution-m must be in [0.01, tile_size_m / 4 = {tc.tile_size_m / 4:g}] m, got {cfg.resolution_m}"
        )
    if not -1 <= cfg.perspective_level < tc.num_levels:
        raise ConfigError(
            f"--perspective-level must be -1 (top level) or in [0, {tc.num_levels - 1}], got {cfg.perspective_level}"
        )
    out = check_output(cfg.output, (".png",), "--output")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    terrain = TileTerrain(tc, 1, "cpu", torch.Generator().manual_seed(0))
    rows, cols = tc.num_levels, tc.num_cols
    images = [[tile_height_image(terrain, r * cols + c, cfg.resolution_m) for c in range(cols)] for r in range(rows)]
    world = np.block(images)
    types = column_types(tc)

    fig = plt.figure(figsize=(19, 8))
    ax = fig.add_axes((0.08, 0.1, 0.47, 0.8))
    size = tc.tile_size_m
    vmin, vmax = float(np.percentile(world, 1)), float(np.percentile(world, 99))
    im = ax.imshow(world, origin="lower", cmap="terrain", extent=(0, cols * size, 0, rows * size), vmin=vmin, vmax=vmax)
    for c in range(1, cols):
        ax.axvline(c * size, color="k", lw=0.4)
    for r in range(1, rows):
        ax.axhline(r * size, color="k", lw=0.4)
    ax.set_xticks([(c + 0.5) * size for c in range(cols)])
    ax.set_xticklabels([TERRAIN_TYPES[t] for t in types], rotation=60, ha="right", fontsize=8)
    ax.set_yticks([(r + 0.5) * size for r in range(rows)])
    ax.set_yticklabels([f"level {r} (d={tc.difficulty(r):.2f})" for r in range(rows)], fontsize=8)
    ax.set_title(f"{rows} x {cols} tiles of {size:g} m, seed {tc.seed}: height (m)")
    fig.colorbar(im, ax=ax, fraction=0.025, pad=0.01)

    level = rows - 1 if cfg.perspective_level < 0 else cfg.perspective_level
    shown = [t for t in range(len(TERRAIN_TYPES)) if t in types]
    for k, t in enumerate(shown):
        col = types.index(t)
        img = tile_height_image(terrain, level * cols + col, 0.1)
        ax3 = cast("Axes3D", fig.add_axes((0.58 + 0.105 * (k % 4), 0.52 - 0.42 * (k // 4), 0.11, 0.4), projection="3d"))
        n = img.shape[0]
        g = np.linspace(-size / 2, size / 2, n)
        gx, gy = np.meshgrid(g, g)
        ax3.plot_surface(
            gx,
            gy,
            img,
            cmap="terrain",
            vmin=vmin,
            vmax=vmax,
            rstride=1,
            cstride=1,
            linewidth=0,
            antialiased=False,
        )
        ax3.set_title(f"{TERRAIN_TYPES[t]}\nlevel {level}", fontsize=9)
        ax3.set_box_aspect((1, 1, max(0.15, (img.max() - img.min()) / size)))
        ax3.view_init(elev=35, azim=-60)
        ax3.set_axis_off()
    atomic_write(out, lambda p: fig.savefig(p, dpi=80, bbox_inches="tight", pad_inches=0.1))
    plt.close(fig)
    print(f"wrote {out}")
    return out
