"""Reward terms of the paper's Table "Reward Function Elements", one pure function each.

Every term maps a :class:`RewardInputs` (tensors of one policy step, N envs) and the
:class:`RewardParams` to a tensor [N] *before* weighting. The env multiplies each term by its
weight and by the policy time step ``dt`` (0.02 s), as legged_gym does, so the weights of the
paper's table keep their meaning per second of simulated time. Signs live in the weights:
penalties return positive values and have negative weights.

The paper's table has 23 rows. Two terms the field always carries beside them are added:
``termination`` (an episode that ends by a fall) and ``joint_pos_limits`` (soft joint limits),
plus ``base_height_sq``, legged_gym's squared base-height error used by the CPU preset. Where the
table's formula is ambiguous, each function's docstring states the reading chosen and why.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch


@dataclass
class RewardInputs:
    """Everything a reward term may read, for N envs at one policy step (SI units)."""

    base_lin_vel_b: torch.Tensor
    """[N, 3] base linear velocity, base frame (m/s)."""
    base_ang_vel_b: torch.Tensor
    """[N, 3] base angular velocity, base frame (rad/s)."""
    projected_gravity_b: torch.Tensor
    """[N, 3] unit gravity direction in the base frame."""
    base_height_m: torch.Tensor
    """[N] base height above the ground under it (m)."""
    joint_pos_rad: torch.Tensor
    """[N, 6] joint angles."""
    joint_vel: torch.Tensor
    """[N, 6] joint velocities (rad/s)."""
    joint_acc: torch.Tensor
    """[N, 6] joint accelerations over the last policy step (rad/s^2)."""
    joint_torque: torch.Tensor
    """[N, 6] applied joint torques (N m)."""
    actions: torch.Tensor
    """[N, 6] current actions."""
    last_actions: torch.Tensor
    """[N, 6] previous actions."""
    commands: torch.Tensor
    """[N, 3] commanded (v_x m/s, v_y m/s, yaw rate rad/s), base frame."""
    foot_pos_b: torch.Tensor
    """[N, 2, 3] foot centres relative to the base, yaw-and-tilt base frame (m)."""
    foot_height_m: torch.Tensor
    """[N, 2] foot sole height above the ground (m) (centre height minus foot radius)."""
    foot_vel_w: torch.Tensor
    """[N, 2, 3] foot velocities, world frame (m/s)."""
    foot_force: torch.Tensor
    """[N, 2] foot normal contact force (N)."""
    foot_contact: torch.Tensor
    """[N, 2] bool, foot in contact (force above the contact threshold)."""
    first_contact: torch.Tensor
    """[N, 2] bool, foot touched down during this step."""
    air_time_s: torch.Tensor
    """[N, 2] duration of the swing that ends at this touchdown (valid where first_contact)."""
    last_air_time_s: torch.Tensor
    """[N, 2] duration of each foot's last completed swing (s)."""
    last_swing_height_m: torch.Tensor
    """[N, 2] apex height of each foot's last completed swing (m)."""
    reference_stance: torch.Tensor
    """[N, 2] bool, the gait clock's reference contact C_i (True = stance)."""
    foot_height_target_m: torch.Tensor
    """[N, 2] the paper's reference swing height for each foot (m)."""
    num_collisions: torch.Tensor
    """[N] number of non-foot links touching the ground."""
    base_lin_acc_xy: torch.Tensor
    """[N, 2] base xy acceleration over the last step (m/s^2)."""
    last_base_lin_acc_xy: torch.Tensor
    """[N, 2] base xy acceleration over the step before."""
    terminated: torch.Tensor
    """[N] bool, the episode ends by a fall (not a timeout) at this step."""
    joint_pos_limits: torch.Tensor
    """[6, 2] soft lower/upper joint limits (rad)."""


@dataclass
class RewardParams:
    """Constants the reward terms use (paper Table "Parameters Setup" where it gives them)."""

    base_height_target_m: float = 0.66
    """Target base height (paper: 0.66 m)."""
    feet_height_max_m: float = 0.03
    """Apex of the reference swing trajectory, h_feet^max (paper: 0.03 m)."""
    tracking_sigma: float = 0.25
    """exp(-err / sigma); the paper's exp(-4 err) is sigma = 0.25. Under the paper's commands a robot
    that stands still keeps 0.71 of the linear term on average (legged_gym, commands to 1 m/s: 0.19);
    0.0625 scales sigma to the command range (0.36; docs/recipe.md)."""
    air_time_min_s: float = 0.1
    """t_min: swings shorter than this are penalised by ``feet_air_time``."""
    air_time_max_s: float = 0.25
    """Air time is credited up to half the gait period (the reference swing)."""
    max_contact_force_n: float = 250.0
    """f_max: foot force above this is penalised (about 1.4 x the P1's weight)."""
    min_feet_distance_m: float = 0.115
    """Lateral foot distance below which ``feet_distance`` penalises."""
    soft_torque_fraction: float = 0.9
    """Torque above this fraction of the 80 N m limit is penalised."""
    effort_limit_nm: float = 80.0
    """Joint torque limit."""
    feet_velocity_height_m: float = 0.05
    """r^fv acts on feet lower than this (paper: 0.05 m)."""
    hip_joint_ids: tuple[int, ...] = (0, 3)
    """Joints of ``hip_position``: the abduction (hip roll) joints, see the term."""
    min_command_norm: float = 0.1
    """Below this command norm (m/s) the air-time reward is off (standing)."""


# ---------------------------------------------------------------- velocity tracking
def tracking_lin_vel(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """exp(-||v_xy^cmd - v_xy||^2 / sigma), base frame (paper weight 7.5)."""
    err = torch.sum((s.commands[:, :2] - s.base_lin_vel_b[:, :2]) ** 2, dim=1)
    return torch.exp(-err / p.tracking_sigma)


def tracking_ang_vel(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """exp(-(w_z^cmd - w_z)^2 / sigma) (paper weight 4.0)."""
    err = (s.commands[:, 2] - s.base_ang_vel_b[:, 2]) ** 2
    return torch.exp(-err / p.tracking_sigma)


def lin_vel_z(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """v_z^2, base frame (paper weight -0.5)."""
    return s.base_lin_vel_b[:, 2] ** 2


def ang_vel_xy(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """w_x^2 + w_y^2, base frame (paper weight -0.06)."""
    return torch.sum(s.base_ang_vel_b[:, :2] ** 2, dim=1)


def lin_vel_smooth(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """||a_xy^t - a_xy^(t-1)||, change of the base's xy acceleration (paper weight -0.05)."""
    return torch.linalg.norm(s.base_lin_acc_xy - s.last_base_lin_acc_xy, dim=1)


# ---------------------------------------------------------------- posture
def orientation(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """g_x^2 + g_y^2 of the projected gravity (paper weight -6.0)."""
    return torch.sum(s.projected_gravity_b[:, :2] ** 2, dim=1)


def base_height(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """|h^target - h| (the table's norm of a scalar) (paper weight -10.0)."""
    return torch.abs(p.base_height_target_m - s.base_height_m)


def base_height_sq(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """(h^target - h)^2, legged_gym's form (not in the paper's table)."""
    return (p.base_height_target_m - s.base_height_m) ** 2


def hip_position(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """Sum |q_hip - q_hip^default| over the abduction joints (paper weight -1.5).

    The P1's joints are abad (hip roll, joints 0 and 3), hip (pitch) and knee. The paper's q_hip is
    read as the abad joint: the hip pitch joint swings every step, so penalising it would fight the
    gait, while humanoid-gym's ``default_joint_pos`` term and LimX's point-foot configs penalise the
    lateral (roll/yaw) hip joints only. The default angle of every P1 joint is 0.
    """
    return torch.sum(torch.abs(s.joint_pos_rad[:, list(p.hip_joint_ids)]), dim=1)


# ---------------------------------------------------------------- effort and smoothness
def joint_acc(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """Sum qddot^2 (paper weight -2.5e-7)."""
    return torch.sum(s.joint_acc**2, dim=1)


def action_rate(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """||a_t - a_(t-1)||^2 (paper weight -0.01)."""
    return torch.sum((s.actions - s.last_actions) ** 2, dim=1)


def joint_torque(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """||tau||^2 (paper weight -2.5e-5)."""
    return torch.sum(s.joint_torque**2, dim=1)


def torque_limits(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """Sum max(|tau| - tau_limit, 0) (paper weight -0.1).

    The paper gives no tau_limit. The actuators clip at the P1's 80 N m, so a hard limit of
    80 N m would never be exceeded; the limit is the soft one, ``soft_torque_fraction`` x 80 N m =
    72 N m, as legged_gym's ``soft_torque_limit`` (0.9).
    """
    limit = p.soft_torque_fraction * p.effort_limit_nm
    return torch.sum(torch.clamp(torch.abs(s.joint_torque) - limit, min=0.0), dim=1)


def joint_pos_limits(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """Distance (rad) outside the soft joint limits, summed (legged_gym; not in the table)."""
    low = torch.clamp(s.joint_pos_limits[:, 0] - s.joint_pos_rad, min=0.0)
    high = torch.clamp(s.joint_pos_rad - s.joint_pos_limits[:, 1], min=0.0)
    return torch.sum(low + high, dim=1)


# ---------------------------------------------------------------- feet
def feet_air_time(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """At each touchdown: min(t_air, t_max) - t_min, summed over feet (paper weight 60).

    The table prints ``||max(t_air, t_min)||``; read with legged_gym's air-time term, which pays
    (t_air - t_min) once per step at touchdown. The credit is capped at half the gait period
    (the reference swing) so long hops earn nothing extra, and it is off for standing commands.
    """
    credit = torch.clamp(s.air_time_s, max=p.air_time_max_s) - p.air_time_min_s
    reward = torch.sum(credit * s.first_contact.float(), dim=1)
    moving = torch.linalg.norm(s.commands[:, :2], dim=1) > p.min_command_norm
    return reward * moving.float()


def feet_contact_forces(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """Sum max(f_feet - f_max, 0)^2 (paper weight -0.01); only the excess over f_max counts.

    The table prints ||f_feet - f_max||^2, which would also penalise a foot carrying less than
    f_max, i.e. every swing; the field's term (legged_gym ``feet_contact_forces``) penalises the
    excess only. f_max = 250 N (``RewardParams.max_contact_force_n``): the paper gives no value;
    it is 1.36 x the P1's weight (18.8 kg x 9.81 = 184 N), so a foot may carry the whole robot
    plus the usual impact at touchdown before the term acts.
    """
    return torch.sum(torch.clamp(s.foot_force - p.max_contact_force_n, min=0.0) ** 2, dim=1)


def feet_distance(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """max(d_min - (y_left - y_right), 0)^2, lateral foot distance in the base frame (paper -100).

    The table prints ||p_left - p_right||^2; a penalty on the plain distance would pull the feet
    together, so the term penalises feet closer (or crossed) than ``min_feet_distance_m``, as the
    field's feet-distance terms do.
    """
    lateral = s.foot_pos_b[:, 0, 1] - s.foot_pos_b[:, 1, 1]
    return torch.clamp(p.min_feet_distance_m - lateral, min=0.0) ** 2


def feet_position_x(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """|p_x^left - p_x^right| in the base frame (paper weight -3.0)."""
    return torch.abs(s.foot_pos_b[:, 0, 0] - s.foot_pos_b[:, 1, 0])


def unbalance_feet_height(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """|h_left^max - h_right^max| of the last swings, at each touchdown (paper weight -60).

    Evaluated at touchdowns only (when a new swing apex is known), like the air-time term.
    """
    diff = torch.abs(s.last_swing_height_m[:, 0] - s.last_swing_height_m[:, 1])
    return diff * s.first_contact.any(dim=1).float()


def unbalance_feet_air_time(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """|t_left^air - t_right^air| of the last swings, at each touchdown (paper weight -300)."""
    diff = torch.abs(s.last_air_time_s[:, 0] - s.last_air_time_s[:, 1])
    return diff * s.first_contact.any(dim=1).float()


def target_feet_height(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """sum_i |h_i^target - h_i|, the paper's reference swing trajectory (paper weight -6.0)."""
    return torch.sum(torch.abs(s.foot_height_target_m - s.foot_height_m), dim=1)


def feet_contact_number(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """r^fn = sum_i (+1 if C_i == S_i else -1): contact matches the gait clock (paper weight 2.5)."""
    match = s.reference_stance == s.foot_contact
    return torch.sum(torch.where(match, 1.0, -1.0), dim=1)


def feet_velocity(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """r^fv = sum_i |v_z^foot| x (h_foot < 0.05 m) (paper weight -0.5).

    The paper's formula is the signed v_z. With the negative weight, signed v_z would *reward* a
    foot moving down near the ground (stamping) as much as it penalises lifting; its text describes
    a penalty on the vertical speed of a foot near the ground (soft touchdowns), so the magnitude is
    used.
    """
    near = (s.foot_height_m < p.feet_velocity_height_m).float()
    return torch.sum(torch.abs(s.foot_vel_w[:, :, 2]) * near, dim=1)


# ---------------------------------------------------------------- safety
def collision(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """n_collision: number of non-foot links touching the ground (paper weight -30)."""
    return s.num_collisions.float()


def survival(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """1 per step alive (paper weight -0.05, kept as printed).

    A negative weight on being alive would, on its own, reward dying early. It cannot here: the
    total reward of a step is clipped at 0 from below (``RewardsCfg.only_positive``, as legged_gym),
    so every step alive is worth >= 0 and ending an episode early never raises the return; the term
    only lowers the reward of steps that earn more than 0.05 x dt, by 0.4% of the tracking terms'
    combined maximum (11.5). The sign is therefore harmless and the paper's table is kept as is.
    """
    return torch.ones_like(s.base_height_m)


def termination(s: RewardInputs, p: RewardParams) -> torch.Tensor:
    """1 when the episode ends by a fall, not a timeout (legged_gym; not in the table)."""
    return s.terminated.float()


RewardFn = Callable[[RewardInputs, RewardParams], torch.Tensor]

REWARD_TERMS: dict[str, RewardFn] = {
    fn.__name__: fn
    for fn in (
        tracking_lin_vel,
        tracking_ang_vel,
        lin_vel_z,
        ang_vel_xy,
        orientation,
        base_height,
        joint_acc,
        action_rate,
        feet_air_time,
        joint_torque,
        feet_contact_forces,
        feet_distance,
        unbalance_feet_height,
        unbalance_feet_air_time,
        collision,
        torque_limits,
        target_feet_height,
        feet_position_x,
        hip_position,
        feet_contact_number,
        lin_vel_smooth,
        survival,
        feet_velocity,
        termination,
        joint_pos_limits,
        base_height_sq,
    )
}
"""Every reward term by name: the 23 of the paper's table, then the field's additions."""

PAPER_WEIGHTS: dict[str, float] = {
    "tracking_lin_vel": 7.5,
    "tracking_ang_vel": 4.0,
    "lin_vel_z": -0.5,
    "ang_vel_xy": -0.06,
    "orientation": -6.0,
    "base_height": -10.0,
    "joint_acc": -2.5e-7,
    "action_rate": -0.01,
    "feet_air_time": 60.0,
    "joint_torque": -2.5e-5,
    "feet_contact_forces": -0.01,
    "feet_distance": -100.0,
    "unbalance_feet_height": -60.0,
    "unbalance_feet_air_time": -300.0,
    "collision": -30.0,
    "torque_limits": -0.1,
    "target_feet_height": -6.0,
    "feet_position_x": -3.0,
    "hip_position": -1.5,
    "feet_contact_number": 2.5,
    "lin_vel_smooth": -0.05,
    "survival": -0.05,
    "feet_velocity": -0.5,
    "termination": 0.0,
    "joint_pos_limits": -1.0,
}
"""The paper's Table "Reward Function Elements" (23 rows) plus the two field terms."""

CPU_WEIGHTS: dict[str, float] = {
    "tracking_lin_vel": 2.0,
    "tracking_ang_vel": 1.0,
    "lin_vel_z": -1.0,
    "ang_vel_xy": -0.05,
    "orientation": -5.0,
    "base_height_sq": -10.0,
    "joint_torque": -2.5e-5,
    "joint_acc": -2.5e-7,
    "action_rate": -0.01,
    "feet_contact_number": 0.5,
    "feet_distance": -100.0,
    "joint_pos_limits": -1.0,
}
"""A compact subset, legged_gym-scaled, that learns on flat ground within minutes on a 2-core CPU.

A 2-core CPU probe run before this project learned a blind flat gait with exactly these terms in
24 minutes; the paper's full table, with its large air-time and balance weights,
is available as the ``paper`` reward set.
"""

REWARD_SETS: dict[str, dict[str, float]] = {"paper": PAPER_WEIGHTS, "cpu": CPU_WEIGHTS}
"""Named weight sets."""
