"""Flat ground: the simplest terrain component (a plane at z = 0)."""

from __future__ import annotations

import mujoco
import torch


class FlatTerrain:
    """An infinite plane at z = 0; every env starts at its own origin on a square grid.

    Envs live in separate MuJoCo worlds, so they never collide; the grid only keeps the
    world-frame positions of different envs apart in plots and videos.
    """

    name = "flat"
    num_types = 1
    type_names: tuple[str, ...] = ("plane",)

    def __init__(self, spacing_m: float = 3.0, friction: float = 1.0) -> None:
        self.spacing_m = spacing_m
        self.friction = friction

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the ground plane (collides with the robot only, see p1.xml) and a light."""
        g = spec.worldbody.add_geom()
        g.name = "ground"
        g.type = mujoco.mjtGeom.mjGEOM_PLANE
        g.size = [0.0, 0.0, 0.05]
        g.contype = 1
        g.conaffinity = 2
        g.friction = [self.friction, 0.005, 0.0001]
        g.rgba = [0.55, 0.6, 0.55, 1.0]

    def env_origins(self, num_envs: int, device: torch.device | str = "cpu") -> torch.Tensor:
        """[N, 3] spawn origins (m) on a square grid, z = 0."""
        side = int(num_envs**0.5 + 0.999)
        i = torch.arange(num_envs, device=device)
        xy = torch.stack([(i // side).float(), (i % side).float()], dim=1) * self.spacing_m
        return torch.cat([xy, torch.zeros(num_envs, 1, device=device)], dim=1)

    def height(self, xy: torch.Tensor) -> torch.Tensor:
        """Ground height (m) under [..., 2] world points: zeros of shape [...]."""
        return torch.zeros(xy.shape[:-1], device=xy.device, dtype=xy.dtype)

    def terrain_type(self, env_origins: torch.Tensor) -> torch.Tensor:
        """[N] terrain category index of each env (always 0, "plane")."""
        return torch.zeros(env_origins.shape[0], dtype=torch.long, device=env_origins.device)
