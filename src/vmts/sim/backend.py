"""The physics-backend protocol: everything the env (and code outside ``vmts.sim``) may ask of physics.

``MujocoCpuSim`` (MuJoCo C, one ``MjModel`` per env stepped in native threads) implements it; a
GPU backend (MuJoCo Warp, all worlds in one batched model) implements the same methods, so the
env, evaluation, rendering and benchmarks never reach into a backend's internals.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import mujoco
import numpy as np
import torch

from vmts.sim.state import SimState


@runtime_checkable
class PhysicsBackend(Protocol):
    """Batched physics of ``num_envs`` robots, state as torch tensors on ``device``."""

    num_envs: int
    decimation: int
    device: torch.device
    model: mujoco.MjModel
    """The scene the backend was built from (robot + default ground)."""

    def step(self, joint_targets: torch.Tensor, delay_substeps: torch.Tensor | None = None) -> SimState:
        """Advance every env by one policy step of ``decimation`` substeps; [N, 6] PD targets (rad)."""
        ...

    def state(self) -> SimState:
        """The current state (sensors of the last step)."""
        ...

    def joint_state(self) -> tuple[torch.Tensor, torch.Tensor]:
        """[N, nq] qpos and [N, nv] qvel."""
        ...

    def set_root_and_joints(self, env_ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Overwrite the state of envs (resets)."""
        ...

    def add_base_velocity(self, env_ids: torch.Tensor, dv_w: torch.Tensor) -> None:
        """Add [K, 3] world-frame linear velocity to bases (pushes)."""
        ...

    def site_ids(self, names: Sequence[str]) -> list[int]:
        """Ids of named sites."""
        ...

    def site_positions(self, env_ids: torch.Tensor, qpos: torch.Tensor, sites: Sequence[int]) -> torch.Tensor:
        """[K, S, 3] site positions of envs posed at ``qpos`` (kinematics only)."""
        ...

    def set_physical_params(
        self,
        env_ids: Sequence[int],
        payload_kg: np.ndarray,
        com_shift_m: np.ndarray,
        friction: np.ndarray,
        kp_factor: np.ndarray,
        kd_factor: np.ndarray,
        explicit_pd: np.ndarray | None = None,
    ) -> None:
        """Per-env physical parameters (domain randomization)."""
        ...

    def set_worlds(self, worlds: Sequence[mujoco.MjModel]) -> None:
        """Register the worlds (terrain tiles) envs can be moved into."""
        ...

    def set_world(self, env_ids: Sequence[int], world_ids: Sequence[int]) -> None:
        """Move envs into registered worlds."""
        ...

    def data_of(self, env_id: int) -> mujoco.MjData:
        """A host ``MjData`` of one env's current state (rendering, inspection)."""
        ...

    def model_of(self, env_id: int) -> mujoco.MjModel:
        """A host ``MjModel`` of one env's world and physics draw (rendering, inspection)."""
        ...

    def close(self) -> None:
        """Release threads and device memory."""
        ...
