"""Exact ground height of the tiles for batches of points (torch, any device).

The heightfield part reproduces MuJoCo's triangulation of a heightfield cell (the diagonal
joins vertex (i, j) to (i + 1, j + 1)); the box part is a raster on the box grid, exact because
every box edge lies on that grid. Outside its tile an env's ground is the plane z = 0.
"""

from __future__ import annotations

import numpy as np
import torch

from vmts.errors import ConfigError
from vmts.terrain.tile import Tile


def box_raster(tile: Tile, tile_size_m: float, res_m: float) -> np.ndarray:
    """[R, R] highest box top over each cell of the box grid (-inf where no box)."""
    r = int(round(tile_size_m / res_m))
    out = np.full((r, r), -np.inf)
    half = tile_size_m / 2
    for cx, cy, cz, hx, hy, hz in tile.boxes:
        i0, i1 = (int(round((cx - hx + half) / res_m)), int(round((cx + hx + half) / res_m)))
        j0, j1 = (int(round((cy - hy + half) / res_m)), int(round((cy + hy + half) / res_m)))
        i0, j0, i1, j1 = max(i0, 0), max(j0, 0), min(i1, r), min(j1, r)
        out[j0:j1, i0:i1] = np.maximum(out[j0:j1, i0:i1], cz + hz)
    return out


class TileHeights:
    """Height query over a set of tiles.

    Each vertex cell of each tile is one record: the vertex height h00, the four edge
    differences that give both triangles' planes, and the k x k box-raster values over the cell
    (k = vertex spacing / box spacing). A query is then one row gather per point, and a ring of
    zero records around every tile gives the flat ground outside it without a mask.

    Args:
        vertices_m: [T, V, V] heightfield vertex heights (as MuJoCo stores them).
        rasters_m: [T, R, R] box rasters (-inf where no box), R = k (V - 1).
        tile_size_m: Tile side L.
        device: Device of the tables and queries.

    """

    def __init__(
        self,
        vertices_m: np.ndarray,
        rasters_m: np.ndarray,
        tile_size_m: float,
        device: torch.device | str = "cpu",
    ) -> None:
        t, v = vertices_m.shape[:2]
        c = v - 1
        k = rasters_m.shape[1] // c
        if rasters_m.shape[1:] != (k * c, k * c):
            raise ConfigError(f"box raster of shape {rasters_m.shape[1:]} is not a multiple of the {c} x {c} cells")
        h = vertices_m
        h00, h10, h01, h11 = h[:, :-1, :-1], h[:, :-1, 1:], h[:, 1:, :-1], h[:, 1:, 1:]
        planes = np.stack([h00, h10 - h00, h11 - h10, h01 - h00, h11 - h01], axis=-1)  # [T, C, C, 5]
        sub = rasters_m.reshape(t, c, k, c, k).transpose(0, 1, 3, 2, 4).reshape(t, c, c, k * k)  # [j, i, sj * k + si]
        table = np.zeros((t, c + 2, c + 2, 5 + k * k), dtype=np.float32)
        table[..., 5:] = -np.inf
        table[:, 1:-1, 1:-1, :5], table[:, 1:-1, 1:-1, 5:] = planes, sub
        self.table = torch.as_tensor(table.reshape(-1, 5 + k * k), device=device)
        self.tile_size_m = tile_size_m
        self.num_cells = c
        self.sub = k

    def __call__(self, tile_ids: torch.Tensor, xy: torch.Tensor) -> torch.Tensor:
        """Ground height (m) under points.

        Args:
            tile_ids: [N] tile index of each env.
            xy: [N, P, 2] points in the tile frame (m).

        Returns:
            [N, P] heights.

        """
        c, k, w = self.num_cells, self.sub, self.num_cells + 2
        scale = c / self.tile_size_m
        uv = xy * scale + (0.5 * c + 1.0)  # padded cell coordinates
        cell = torch.floor(uv).clamp_(0, c + 1)
        f = uv - cell  # [N, P, 2] position in the cell (any value in the border cells: zero records)
        flat = (cell[..., 1] * w + cell[..., 0]).long() + tile_ids[:, None] * (w * w)
        rec = self.table.index_select(0, flat.flatten()).view(*flat.shape, -1)
        fu, fv = f[..., 0], f[..., 1]
        lower = fu >= fv  # triangle (0,0) (1,0) (1,1), else (0,0) (0,1) (1,1)
        h = (
            rec[..., 0]
            + fu * torch.where(lower, rec[..., 1], rec[..., 4])
            + fv * torch.where(lower, rec[..., 2], rec[..., 3])
        )
        s = torch.floor(f * k).clamp_(0, k - 1)
        box = torch.gather(rec, -1, (s[..., 1] * k + s[..., 0]).long().add_(5)[..., None])[..., 0]
        return torch.maximum(h, box)
