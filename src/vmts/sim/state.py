"""The simulator-agnostic state handed to the env after each policy step."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class SimState:
    """Physics state of all envs after one policy step, as torch tensors on the env device.

    Quaternions are (w, x, y, z). Per-substep quantities are reduced over the substeps of the step
    as documented per field. ``qpos`` and ``qvel`` are the state after the step; sensor-derived
    fields come from MuJoCo's sensor evaluation of the last substep, which runs before that
    substep's integration (5 ms earlier).
    """

    qpos: torch.Tensor
    """[N, 13] base position (world, m), base quaternion, 6 joint angles (rad)."""
    qvel: torch.Tensor
    """[N, 12] base linear velocity (world, m/s), base angular velocity (base frame, rad/s), joint velocities."""
    base_lin_vel_b: torch.Tensor
    """[N, 3] base linear velocity in the base frame (m/s), at the IMU."""
    base_ang_vel_b: torch.Tensor
    """[N, 3] base angular velocity in the base frame (rad/s), gyro at the IMU."""
    foot_pos_w: torch.Tensor
    """[N, 2, 3] foot sphere centres in the world frame (m), left first."""
    foot_vel_w: torch.Tensor
    """[N, 2, 3] foot sphere centre velocities in the world frame (m/s)."""
    foot_force: torch.Tensor
    """[N, 2] normal contact force on each foot (N), maximum over the substeps."""
    link_contact_force: torch.Tensor
    """[N, 7] normal contact force on base, abads, thighs, shanks (N), maximum over the substeps."""
    joint_torque: torch.Tensor
    """[N, 6] actuator torques of the last substep (N m), after the +-80 N m clip."""
    leg_pos_w: torch.Tensor
    """[N, 4, 3] centres of the thigh and shank capsules (L thigh, L shank, R thigh, R shank), world (m)."""
    leg_axis_w: torch.Tensor
    """[N, 4, 3] unit axes of those capsules, world frame."""
    diverged: torch.Tensor | None = None
    """[N] bool, the physics of the env blew up during the step (non-finite or huge state, which
    MuJoCo answers by resetting the world to its default pose); ``None`` = not checked."""
