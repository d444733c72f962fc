"""The curriculum terrain component: tiles written into each env's own MuJoCo model.

Every env has its own ``MjModel`` (see ``vmts.sim.mujoco_cpu``), so every env's world holds just
its current tile, centred at the origin: a 0.1 m heightfield, a pool of boxes for stairs and
obstacles, and flat ground at z = 0 around it (four boxes framing the tile). When the curriculum
moves a robot to another level, the new tile's heights and boxes are written into that env's
model. The world picture (``vmts terrain``) lays the same tiles out as the usual grid.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from vmts.terrain.config import TERRAIN_TYPES, TerrainCfg, validate_terrain_cfg
from vmts.terrain.curriculum import update_levels
from vmts.terrain.generator import Tile, column_types, generate_tiles
from vmts.terrain.heights import TileHeights, box_raster

Z_BASE_M = -2.1
"""Lowest representable heightfield height (the heightfield geom's z)."""
Z_RANGE_M = 4.2
"""Height range of the heightfield: heights in [Z_BASE_M, Z_BASE_M + Z_RANGE_M]."""
GROUND_HALF_M = 50.0
"""The flat ground around a tile reaches this far from the centre."""
_PARK = np.array([0.0, 0.0, -50.0])


def stored_vertices(tile: Tile) -> np.ndarray:
    """[V, V] vertex heights exactly as MuJoCo will see them (float32 normalised data)."""
    data = ((tile.vertices_m - Z_BASE_M) / Z_RANGE_M).astype(np.float32)
    return Z_BASE_M + data.astype(np.float64) * Z_RANGE_M


class TileTerrain:
    """Tile grid + curriculum for N envs.

    Args:
        cfg: Terrain configuration.
        num_envs: Number of envs.
        device: Device of the per-env tensors.
        generator: RNG of the initial and random levels.

    """

    name = "curriculum"
    type_names = TERRAIN_TYPES
    num_types = len(TERRAIN_TYPES)

    def __init__(self, cfg: TerrainCfg, num_envs: int, device: torch.device | str, generator: torch.Generator) -> None:
        self.cfg = validate_terrain_cfg(cfg)
        self.device = torch.device(device)
        self.generator = generator
        self.tiles = generate_tiles(cfg)
        self.max_boxes = max(1, max(len(t.boxes) for t in self.tiles))
        self.num_vertices = self.tiles[0].vertices_m.shape[0]
        verts = np.stack([stored_vertices(t) for t in self.tiles])
        rasters = np.stack([box_raster(t, cfg.tile_size_m, cfg.box_res_m) for t in self.tiles])
        self._hf_data = ((verts - Z_BASE_M) / Z_RANGE_M).astype(np.float32).reshape(len(self.tiles), -1)
        self.heights = TileHeights(verts, rasters, cfg.tile_size_m, self.device)
        self.col_types = torch.tensor(column_types(cfg), device=self.device)
        ids = torch.arange(num_envs, device=self.device)
        self.cols = torch.div(ids * cfg.num_cols, num_envs, rounding_mode="floor")
        top = min(cfg.max_init_level, cfg.num_levels - 1)
        self.levels = torch.randint(0, top + 1, (num_envs,), generator=generator, device=self.device)
        self._models: list[mujoco.MjModel] = []

    # ------------------------------------------------------------------ MuJoCo
    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Heightfield, framing ground boxes and the box pool (collide with the robot only)."""
        half, v = self.cfg.tile_size_m / 2, self.num_vertices
        spec.add_hfield(name="terrain", nrow=v, ncol=v, size=[half, half, Z_RANGE_M, 0.1], userdata=[0.5] * (v * v))
        _ground(
            spec,
            "terrain_hfield",
            mujoco.mjtGeom.mjGEOM_HFIELD,
            [0, 0, Z_BASE_M],
            [0, 0, 0],
            hfield="terrain",
        )
        w = 0.5 * (GROUND_HALF_M - half)
        c = half + w
        for k, (pos, size) in enumerate(
            [
                ([0, c], [GROUND_HALF_M, w]),
                ([0, -c], [GROUND_HALF_M, w]),
                ([c, 0], [w, half]),
                ([-c, 0], [w, half]),
            ]
        ):
            _ground(
                spec,
                f"ground_{k}",
                mujoco.mjtGeom.mjGEOM_BOX,
                [pos[0], pos[1], -0.5],
                [size[0], size[1], 0.5],
            )
        for k in range(self.max_boxes):
            _ground(spec, f"terrain_box_{k}", mujoco.mjtGeom.mjGEOM_BOX, _PARK.tolist(), [0.01, 0.01, 0.01])

    def bind(self, models: list[mujoco.MjModel]) -> None:
        """Remember the envs' models and write every env's initial tile."""
        self._models = models
        m = models[0]
        self._box_ids = [m.geom(f"terrain_box_{k}").id for k in range(self.max_boxes)]
        self._hf_adr = int(m.hfield_adr[0])
        self._hf_n = self.num_vertices**2
        for i in range(len(models)):
            self._write(i)

    def _write(self, env: int) -> None:
        m = self._models[env]
        tile_id = int(self.tile_ids[env])
        m.hfield_data[self._hf_adr : self._hf_adr + self._hf_n] = self._hf_data[tile_id]
        boxes = self.tiles[tile_id].boxes
        for k, gid in enumerate(self._box_ids):
            if k < len(boxes):
                pos, size = boxes[k, :3], boxes[k, 3:]
            else:
                pos, size = _PARK, np.full(3, 0.01)
            m.geom_pos[gid] = pos
            m.geom_size[gid] = size
            m.geom_rbound[gid] = float(np.linalg.norm(size))
            m.geom_aabb[gid] = [0.0, 0.0, 0.0, *size]

    # ------------------------------------------------------------------ per-env queries
    @property
    def tile_ids(self) -> torch.Tensor:
        """[N] tile index of each env (level x num_cols + column)."""
        return self.levels * self.cfg.num_cols + self.cols

    def mesh_index(self) -> torch.Tensor:
        """[N] index of each env's mesh in ``meshes()`` (its tile)."""
        return self.tile_ids

    def meshes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Triangle mesh (vertices, faces) of every tile's world, for ray casting."""
        from vmts.terrain.mesh import tile_mesh

        return [tile_mesh(t, self.cfg.tile_size_m) for t in self.tiles]

    def terrain_type(self) -> torch.Tensor:
        """[N] terrain type index of each env (into ``TERRAIN_TYPES``)."""
        return self.col_types[self.cols]

    def height(self, xy: torch.Tensor, env_ids: torch.Tensor | None = None) -> torch.Tensor:
        """Ground height (m) under [K, ..., 2] points of the worlds of envs ``env_ids`` (default all)."""
        tiles = self.tile_ids if env_ids is None else self.tile_ids[env_ids]
        flat = xy.reshape(xy.shape[0], -1, 2)
        return self.heights(tiles, flat).reshape(xy.shape[:-1])

    def env_origins(self, num_envs: int, device: torch.device | str = "cpu") -> torch.Tensor:
        """[N, 3] spawn origins: the tile centre, on its platform."""
        z = self.height(torch.zeros(num_envs, 1, 2, device=self.device))[:, 0]
        return torch.stack([torch.zeros_like(z), torch.zeros_like(z), z], dim=1).to(device)

    def world_origins(self) -> torch.Tensor:
        """[N, 2] where each env's tile lies in the grid layout of the world picture (m)."""
        size = self.cfg.tile_size_m
        return torch.stack([(self.levels + 0.5) * size, (self.cols + 0.5) * size], dim=1)

    # ------------------------------------------------------------------ curriculum
    def reset(self, env_ids: torch.Tensor, distance_m: torch.Tensor, command_distance_m: torch.Tensor) -> None:
        """Apply the curriculum to envs being reset and write their (possibly new) tiles."""
        if self.cfg.curriculum:
            self.levels[env_ids] = update_levels(
                self.levels[env_ids],
                distance_m,
                command_distance_m,
                self.cfg.tile_size_m,
                self.cfg.num_levels,
                self.generator,
            )
        if self._models:
            for i in env_ids.tolist():
                self._write(i)

    def level_stats(self) -> dict[str, float]:
        """Mean level overall (``terrain_level``) and per terrain type."""
        out = {"terrain_level": float(self.levels.float().mean())}
        types = self.terrain_type()
        for k, name in enumerate(TERRAIN_TYPES):
            mask = types == k
            if mask.any():
                out[f"terrain_level/{name}"] = float(self.levels[mask].float().mean())
        return out


def _ground(spec: mujoco.MjSpec, name: str, kind: mujoco.mjtGeom, pos: list, size: list, hfield: str = "") -> None:
    g = spec.worldbody.add_geom()
    g.name, g.type, g.pos, g.contype, g.conaffinity, g.group = name, kind, pos, 1, 2, 0
    if hfield:
        g.hfieldname = hfield
    else:
        g.size = size
    g.friction = [1.0, 0.005, 0.0001]
    g.rgba = [0.55, 0.6, 0.55, 1.0]
