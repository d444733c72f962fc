"""What the reward terms read: one :class:`RewardInputs` gathered from the env after a physics step."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from vmts.envs.feet import FeetStep
from vmts.envs.gait import gait_reference
from vmts.envs.rewards import RewardInputs
from vmts.rotations import quat_rotate_inverse
from vmts.sim import SimState

if TYPE_CHECKING:
    from vmts.envs.locomotion import LocomotionEnv


def gather_reward_inputs(
    env: LocomotionEnv,
    state: SimState,
    foot_height: torch.Tensor,
    feet: FeetStep,
    lin_acc_xy: torch.Tensor,
    last_lin_acc_xy: torch.Tensor,
) -> RewardInputs:
    """Everything the reward terms read after a physics step, from the env and the step's ``state``.

    No state changes here: the env's ``_advance_trackers`` made them and passes their results in.
    """
    thr = env.cfg.rewards.contact_force_threshold_n
    stance_ref, swing_shape = gait_reference(env.gait_phase())
    foot_rel_w = state.foot_pos_w - env.base_pos_w[:, None, :]
    quat2 = env.base_quat[:, None, :].expand(-1, 2, -1)
    inputs = RewardInputs(
        base_lin_vel_b=env.base_lin_vel_b,
        base_ang_vel_b=env.base_ang_vel_b,
        projected_gravity_b=env.projected_gravity_b,
        base_height_m=env.base_height,
        joint_pos_rad=env.joint_pos,
        joint_vel=env.joint_vel,
        joint_acc=(env.joint_vel - env.last_joint_vel) / env.dt,
        joint_torque=state.joint_torque,
        actions=env.actions,
        last_actions=env.last_actions,
        commands=env.commands,
        foot_pos_b=quat_rotate_inverse(quat2, foot_rel_w),
        foot_height_m=foot_height,
        foot_vel_w=state.foot_vel_w,
        foot_force=state.foot_force,
        foot_contact=feet.contact,
        first_contact=feet.first_contact,
        air_time_s=feet.air_time_s,
        last_air_time_s=env.feet.last_air_time,
        last_swing_height_m=env.feet.last_swing_height,
        reference_stance=stance_ref,
        foot_height_target_m=env.cfg.rewards.params.feet_height_max_m * swing_shape,
        num_collisions=(state.link_contact_force > thr).sum(dim=1),
        base_lin_acc_xy=lin_acc_xy,
        last_base_lin_acc_xy=last_lin_acc_xy,
        terminated=torch.zeros(env.num_envs, dtype=torch.bool, device=env.device),
        joint_pos_limits=env.soft_joint_limits,
    )
    return inputs
