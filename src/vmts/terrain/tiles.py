"""The curriculum terrain component: tiles written into each env's own MuJoCo model.

Every env has its own ``MjModel`` (see ``vmts.sim.mujoco_cpu``), so every env's world holds just
its current tile, centred at the origin: its ground (a floor plane, a 0.5 m or a 0.1 m heightfield,
whichever the tile uses; the others are parked far below), a pool of boxes for stairs and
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
from vmts.terrain.generator import COARSE_RES_M, Z_BASE_M, Z_RANGE_M, Tile, column_types, generate_tiles, hfield_data
from vmts.terrain.heights import TileHeights, box_raster

GROUND_HALF_M = 50.0
"""The flat ground around a tile reaches this far from the centre."""
_PARK = np.array([0.0, 0.0, -50.0])
_PARK_Z = -60.0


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
        verts = np.stack([t.vertices_m for t in self.tiles])
        rasters = np.stack([box_raster(t, cfg.tile_size_m, cfg.box_res_m) for t in self.tiles])
        self.num_coarse = int(round(cfg.tile_size_m / COARSE_RES_M)) + 1
        self.heights = TileHeights(verts, rasters, cfg.tile_size_m, self.device)
        self.col_types = torch.tensor(column_types(cfg), device=self.device)
        ids = torch.arange(num_envs, device=self.device)
        self.cols = torch.div(ids * cfg.num_cols, num_envs, rounding_mode="floor")
        top = min(cfg.max_init_level, cfg.num_levels - 1)
        self.levels = torch.randint(0, top + 1, (num_envs,), generator=generator, device=self.device)
        self._models: list[mujoco.MjModel] = []

    # ------------------------------------------------------------------ MuJoCo
    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Heightfields, floor, framing ground boxes and the box pool (collide with the robot only).

        The tile geoms are static geoms that move when an env changes tile, so the mid-phase is
        disabled: MuJoCo's per-body BVH of the world body is built once at compile time and would
        keep the compile-time positions; without it every pair is culled by its current AABB.
        """
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_MIDPHASE
        half = self.cfg.tile_size_m / 2
        for name, v in (("fine", self.num_vertices), ("coarse", self.num_coarse)):
            spec.add_hfield(name=name, nrow=v, ncol=v, size=[half, half, Z_RANGE_M, 0.1], userdata=[0.5] * (v * v))
            _ground(spec, f"hfield_{name}", mujoco.mjtGeom.mjGEOM_HFIELD, [0, 0, _PARK_Z], [0, 0, 0], hfield=name)
        # Compiled away from the body frame: a geom compiled at its body's frame is flagged
        # geom_sameframe and then ignores later geom_pos writes.
        _ground(spec, "floor", mujoco.mjtGeom.mjGEOM_PLANE, [0, 0, _PARK_Z], [0, 0, 0.05])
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
        self._hf = {
            name: (m.geom(f"hfield_{name}").id, int(m.hfield_adr[m.hfield(name).id]), int(m.hfield(name).nrow[0]) ** 2)
            for name in ("fine", "coarse")
        }
        self._floor_id = m.geom("floor").id
        self._pool = [self._pool_arrays(t) for t in self.tiles]
        self._written = [-1] * len(models)
        for i in range(len(models)):
            self._write(i)

    def _pool_arrays(self, tile: Tile) -> tuple[np.ndarray, ...]:
        """geom_pos, _size, _rbound, _aabb, _contype of the box pool for a tile (unused boxes parked)."""
        k, used = self.max_boxes, len(tile.boxes)
        pos, size = np.tile(_PARK, (k, 1)), np.full((k, 3), 0.01)
        pos[:used], size[:used] = tile.boxes[:, :3], tile.boxes[:, 3:]
        aabb = np.concatenate([np.zeros((k, 3)), size], axis=1)
        contype = (np.arange(k) < used).astype(np.int32)
        return pos, size, np.linalg.norm(size, axis=1), aabb, contype

    def _write(self, env: int) -> None:
        tile_id = int(self.tile_ids[env])
        if self._written[env] == tile_id:
            return
        m, tile = self._models[env], self.tiles[tile_id]
        for name, (gid, adr, size) in self._hf.items():
            used = tile.ground == name
            if used:
                heights = tile.vertices_m if name == "fine" else tile.coarse_vertices_m
                m.hfield_data[adr : adr + size] = hfield_data(heights)
            m.geom_pos[gid, 2] = Z_BASE_M if used else _PARK_Z
            m.geom_contype[gid] = 1 if used else 0
        used = tile.ground == "box"
        m.geom_pos[self._floor_id, 2] = tile.floor_m if used else _PARK_Z
        m.geom_contype[self._floor_id] = 1 if used else 0
        pos, size, rbound, aabb, contype = self._pool[tile_id]
        ids = self._box_ids
        m.geom_pos[ids], m.geom_size[ids], m.geom_rbound[ids], m.geom_aabb[ids] = pos, size, rbound, aabb
        m.geom_contype[ids] = contype  # parked boxes and ground collide with nothing: fewer pair tests
        self._written[env] = tile_id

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
