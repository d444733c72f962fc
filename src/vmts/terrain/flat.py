"""Flat ground: the simplest terrain component (a plane at z = 0)."""

from __future__ import annotations

import mujoco
import numpy as np
import torch


class FlatTerrain:
    """An infinite plane at z = 0, no curriculum; every env spawns at its world's origin."""

    name = "flat"
    type_names: tuple[str, ...] = ("plane",)
    num_types = 1

    def __init__(self, num_envs: int = 1, device: torch.device | str = "cpu") -> None:
        self.device = torch.device(device)
        self.num_envs = num_envs

    def add_to_spec(self, spec: mujoco.MjSpec, tile_id: int = 0) -> None:
        """Add the ground plane (collides with the robot only, see p1.xml); one ground for every ``tile_id``."""
        g = spec.worldbody.add_geom()
        g.name = "ground"
        g.type = mujoco.mjtGeom.mjGEOM_PLANE
        g.size = [0.0, 0.0, 0.05]
        g.contype = 1
        g.conaffinity = 2
        g.group = 0
        g.friction = [1.0, 0.005, 0.0001]
        g.rgba = [0.55, 0.6, 0.55, 1.0]

    def env_origins(self, num_envs: int, device: torch.device | str = "cpu") -> torch.Tensor:
        """[N, 3] spawn origins (zeros)."""
        return torch.zeros(num_envs, 3, device=device)

    def height(self, xy: torch.Tensor, env_ids: torch.Tensor | None = None) -> torch.Tensor:
        """Ground height (m) under [K, ..., 2] points: zeros of shape [K, ...]."""
        return torch.zeros(xy.shape[:-1], device=xy.device, dtype=xy.dtype)

    def mesh_index(self) -> torch.Tensor:
        """[N] index of each env's mesh in ``meshes()`` (all 0)."""
        return torch.zeros(self.num_envs, dtype=torch.long, device=self.device)

    def meshes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """One mesh: a 100 m square of the plane z = 0 (two triangles)."""
        h = 50.0
        verts = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], dtype=np.float32)
        return [(verts, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32))]

    def terrain_type(self) -> torch.Tensor:
        """[N] terrain category index of each env (always 0, "plane")."""
        return torch.zeros(self.num_envs, dtype=torch.long, device=self.device)

    def reset(
        self,
        env_ids: torch.Tensor,
        distance_m: torch.Tensor,
        progress_m: torch.Tensor,
        command_distance_m: torch.Tensor,
        survived: torch.Tensor,
    ) -> None:
        """No curriculum on flat ground."""

    def level_stats(self) -> dict[str, float]:
        """No levels on flat ground."""
        return {}
