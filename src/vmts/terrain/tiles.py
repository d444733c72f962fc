"""The curriculum terrain component: the tile grid, its curriculum and each tile's MuJoCo world.

Every env has its own ``MjModel`` (see ``vmts.sim.mujoco_cpu``), so every env's world holds just
its current tile, centred at the origin: its ground (a floor plane, a 0.5 m or a 0.2 m
heightfield, whichever the tile uses), its boxes (stairs, obstacles), and flat ground at z = 0
around it (the floor plane itself, or four boxes framing the tile where the tile dips below 0).
Each tile is compiled once; when the curriculum moves a robot to another level, the env's model
takes the new tile's arrays (``MujocoCpuSim.set_world``, with the env's randomized physics
re-applied). The world picture (``vmts terrain``) lays the same tiles out as the usual grid.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from vmts.terrain.config import TERRAIN_TYPES, TerrainCfg, validate_terrain_cfg
from vmts.terrain.curriculum import initial_levels, update_levels
from vmts.terrain.generator import column_types, generate_tiles
from vmts.terrain.heights import TileHeights, box_raster
from vmts.terrain.mesh import tile_mesh
from vmts.terrain.tile import Tile, frame_boxes, hfield_data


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
        verts = np.stack([t.vertices_m for t in self.tiles])
        rasters = np.stack([box_raster(t, cfg.tile_size_m, cfg.box_res_m) for t in self.tiles])
        self.heights = TileHeights(verts, rasters, cfg.tile_size_m, self.device)
        self.col_types = torch.tensor(column_types(cfg), device=self.device)
        ids = torch.arange(num_envs, device=self.device)
        self.cols = torch.div(ids * cfg.num_cols, num_envs, rounding_mode="floor")
        self.levels = initial_levels(
            self.terrain_type(), cfg.init_level_cap, cfg.init_levels, generator, self.num_types
        )

    # ------------------------------------------------------------------ MuJoCo
    def add_to_spec(self, spec: mujoco.MjSpec, tile_id: int = 0) -> None:
        """Add one tile's world (ground, boxes, flat ground around it) to a robot spec.

        Every tile is compiled into a model of its own (``vmts.sim.scene.build_tile_models``), so
        no geom ever moves after compilation and MuJoCo's mid-phase stays valid.
        """
        add_tile_to_spec(spec, self.tiles[tile_id], self.cfg)

    def write_heightfields(self, model: mujoco.MjModel, tile_id: int) -> None:
        """Write a tile's heights into its compiled model.

        MuJoCo rescales heightfield data given at compile time to [0, 1]; data written into
        ``hfield_data`` afterwards is used as is, which keeps the heights exact.
        """
        tile = self.tiles[tile_id]
        if tile.hfield_vertices_m is not None:
            adr = int(model.hfield_adr[0])
            data = hfield_data(tile.hfield_vertices_m, tile.hfield_z_m)
            model.hfield_data[adr : adr + data.size] = data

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

    # ------------------------------------------------------------------ curriculum
    def reset(
        self,
        env_ids: torch.Tensor,
        distance_m: torch.Tensor,
        progress_m: torch.Tensor,
        command_distance_m: torch.Tensor,
        survived: torch.Tensor,
    ) -> None:
        """Apply the curriculum to envs being reset (the env then swaps in their new tiles' models).

        See :func:`vmts.terrain.curriculum.update_levels` for the arguments.
        """
        if self.cfg.curriculum:
            self.levels[env_ids] = update_levels(
                self.levels[env_ids],
                distance_m,
                progress_m,
                command_distance_m,
                survived,
                self.cfg.num_levels,
                self.cfg.promote_threshold_m,
                self.cfg.promote_tracking,
                self.generator,
            )

    def level_stats(self) -> dict[str, float]:
        """Mean level overall (``terrain_level``) and per terrain type."""
        types, levels = self.terrain_type(), self.levels.float()
        counts = torch.bincount(types, minlength=len(TERRAIN_TYPES)).tolist()
        sums = torch.bincount(types, weights=levels, minlength=len(TERRAIN_TYPES)).tolist()
        out = {"terrain_level": float(levels.mean())}
        for name, count, total in zip(TERRAIN_TYPES, counts, sums, strict=True):
            if count:
                out[f"terrain_level/{name}"] = total / count
        return out


def add_tile_to_spec(spec: mujoco.MjSpec, tile: Tile, cfg: TerrainCfg) -> None:
    """A tile's world: its ground (floor plane or heightfield), its boxes, the flat ground around it.

    A world holds only the geoms its tile needs, so tiles of one type share a layout (same geoms
    and sizes; ``MujocoCpuSim`` steps envs in runs of one layout and moves an env to another level
    of its column by copying the arrays that differ). A heightfield's geom sits at the tile's
    lowest height and its elevation range is the tile's height range (``Tile.hfield_z_m``), so
    robot parts above the ground are culled before MuJoCo's per-cell tests.
    """
    half = cfg.tile_size_m / 2
    if tile.ground == "box" or tile.surround == "floor":
        z = tile.floor_m if tile.ground == "box" else 0.0
        _ground(spec.worldbody, "floor", mujoco.mjtGeom.mjGEOM_PLANE, [0, 0, z], [0, 0, 0.05])
    if tile.hfield_vertices_m is not None:
        v = tile.hfield_vertices_m.shape[0]
        low, span = tile.hfield_z_m  # heights are written after compiling (write_heightfields)
        spec.add_hfield(name=tile.ground, nrow=v, ncol=v, size=[half, half, span, 0.1], userdata=[0.5] * (v * v))
        _ground(spec.worldbody, "hfield", mujoco.mjtGeom.mjGEOM_HFIELD, [0, 0, low], [0, 0, 0], hfield=tile.ground)
    # Boxes go into static bodies of their own, a compact group each: MuJoCo first tests bodies'
    # bounding boxes and only then walks a body's geom tree, which the infinite floor would not prune.
    if tile.surround == "frame":
        for k, box in enumerate(frame_boxes(cfg.tile_size_m)):
            body = spec.worldbody.add_body(name=f"frame_{k}")
            _ground(body, f"ground_{k}", mujoco.mjtGeom.mjGEOM_BOX, box[:3].tolist(), box[3:].tolist())
    groups = np.zeros(len(tile.boxes), dtype=int) if tile.box_groups is None else tile.box_groups
    for g in np.unique(groups).tolist():
        body = spec.worldbody.add_body(name=f"terrain_boxes_{g}")
        for k in np.flatnonzero(groups == g).tolist():
            box = tile.boxes[k]
            _ground(body, f"terrain_box_{k}", mujoco.mjtGeom.mjGEOM_BOX, box[:3].tolist(), box[3:].tolist())


def _ground(body: mujoco.MjsBody, name: str, kind: mujoco.mjtGeom, pos: list, size: list, hfield: str = "") -> None:
    g = body.add_geom()
    g.name, g.type, g.pos, g.group = name, kind, pos, 0
    g.contype, g.conaffinity = 1, 2
    if hfield:
        g.hfieldname = hfield
    else:
        g.size = size
    g.friction = [1.0, 0.005, 0.0001]
    g.rgba = [0.55, 0.6, 0.55, 1.0]
