"""Exact ground height of the tiles for batches of points (torch, any device).

The heightfield part reproduces MuJoCo's triangulation of a heightfield cell (the diagonal
joins vertex (i, j) to (i + 1, j + 1)); the box part is a raster on the box grid, exact because
every box edge lies on that grid. Outside its tile an env's ground is the plane z = 0.
"""

from __future__ import annotations

import numpy as np
import torch

from vmts.terrain.generator import Tile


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

    Args:
        vertices_m: [T, V, V] heightfield vertex heights (as MuJoCo stores them).
        rasters_m: [T, R, R] box rasters (-inf where no box).
        tile_size_m: Tile side L.

    """

    def __init__(
        self,
        vertices_m: np.ndarray,
        rasters_m: np.ndarray,
        tile_size_m: float,
        device: torch.device | str = "cpu",
    ) -> None:
        self.vertices = torch.as_tensor(vertices_m, dtype=torch.float32, device=device)
        self.rasters = torch.as_tensor(rasters_m, dtype=torch.float32, device=device)
        self.tile_size_m = tile_size_m
        self.num_vertices = self.vertices.shape[1]
        self.num_raster = self.rasters.shape[1]

    def __call__(self, tile_ids: torch.Tensor, xy: torch.Tensor) -> torch.Tensor:
        """Ground height (m) under points.

        Args:
            tile_ids: [N] tile index of each env.
            xy: [N, P, 2] points in the tile frame (m).

        Returns:
            [N, P] heights.

        """
        half = 0.5 * self.tile_size_m
        x, y = xy[..., 0], xy[..., 1]
        inside = (x.abs() < half) & (y.abs() < half)
        t = tile_ids[:, None].expand_as(x)
        cells = self.num_vertices - 1
        u = (x + half) * (cells / self.tile_size_m)
        v = (y + half) * (cells / self.tile_size_m)
        i0 = torch.clamp(torch.floor(u), 0, cells - 1)
        j0 = torch.clamp(torch.floor(v), 0, cells - 1)
        fu, fv = u - i0, v - j0
        nv = self.num_vertices
        idx = t * (nv * nv) + j0.long() * nv + i0.long()  # flat index of vertex (i0, j0)
        vert = self.vertices
        h00, h10 = vert.take(idx), vert.take(idx + 1)
        h01, h11 = vert.take(idx + nv), vert.take(idx + nv + 1)
        lower = h00 + fu * (h10 - h00) + fv * (h11 - h10)  # triangle (0,0) (1,0) (1,1)
        upper = h00 + fv * (h01 - h00) + fu * (h11 - h01)  # triangle (0,0) (0,1) (1,1)
        h = torch.where(fu >= fv, lower, upper)
        r = self.num_raster
        ri = torch.clamp(torch.floor((x + half) * (r / self.tile_size_m)), 0, r - 1).long()
        rj = torch.clamp(torch.floor((y + half) * (r / self.tile_size_m)), 0, r - 1).long()
        h = torch.maximum(h, self.rasters.take(t * (r * r) + rj * r + ri))
        return torch.where(inside, h, torch.zeros_like(h))
