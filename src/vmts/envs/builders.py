"""The env's parts built from its config: the physics backend and the depth camera."""

from __future__ import annotations

import mujoco
import torch

from vmts.envs.config import EnvCfg
from vmts.robots.p1 import LEG_CAPSULES
from vmts.sensors.depth_camera import DepthCamera, DepthCameraCfg, validate_depth_cfg
from vmts.sensors.raycaster import MeshRaycaster
from vmts.sim import MujocoCpuSim, PhysicsBackend
from vmts.terrain import FlatTerrain, TileTerrain


def make_backend(cfg: EnvCfg, scene: mujoco.MjModel, device: torch.device) -> PhysicsBackend:
    """The physics backend ``cfg.sim.backend`` names, built over the compiled scene."""
    if cfg.sim.backend == "mujoco_warp":
        from vmts.sim.mujoco_warp import MujocoWarpSim

        s = cfg.sim
        return MujocoWarpSim(
            scene, cfg.num_envs, cfg.decimation, device, s.nconmax, s.njmax, cfg.robot, s.graph_capture
        )
    return MujocoCpuSim(scene, cfg.num_envs, cfg.decimation, cfg.nthread, device=device)


def make_depth_camera(
    cfg: DepthCameraCfg,
    terrain: FlatTerrain | TileTerrain,
    model: mujoco.MjModel,
    num_envs: int,
    device: torch.device,
    generator: torch.Generator,
) -> DepthCamera | None:
    """The student's depth camera over the terrain's meshes (and the robot's leg capsules), or None when disabled."""
    if not cfg.enabled:
        return None
    validate_depth_cfg(cfg)
    legs = [model.geom(g).id for g in LEG_CAPSULES]
    leg_shape = (  # half-lengths and radii of the capsules (m)
        torch.tensor(model.geom_size[legs, 1], dtype=torch.float32, device=device),
        torch.tensor(model.geom_size[legs, 0], dtype=torch.float32, device=device),
    )
    raycaster = MeshRaycaster(terrain.meshes(), cfg.device or str(device))
    return DepthCamera(cfg, raycaster, num_envs, device, generator, leg_shape)


def soft_joint_limits(model: mujoco.MjModel, device: torch.device, soft: float = 0.95) -> torch.Tensor:
    """[6, 2] joint limits (rad) shrunk about their middles to ``soft`` of their range.

    legged_gym's ``soft_dof_pos_limit``: the joint-limit reward keeps the joints inside them.
    """
    ranges = torch.tensor(model.jnt_range[1:], dtype=torch.float32, device=device)
    mid, half = ranges.mean(dim=1), 0.5 * (ranges[:, 1] - ranges[:, 0])
    return torch.stack([mid - soft * half, mid + soft * half], dim=1)
