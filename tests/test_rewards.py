"""Each reward term against a value computed by hand for a 2-env batch."""

import math

import pytest
import torch

from vmts.envs import rewards as rw
from vmts.envs.rewards import PAPER_WEIGHTS, REWARD_TERMS, RewardInputs, RewardParams


def make_inputs(**over) -> RewardInputs:
    n = 2
    z = lambda *s: torch.zeros(*s)  # noqa: E731
    base = dict(
        base_lin_vel_b=z(n, 3),
        base_ang_vel_b=z(n, 3),
        projected_gravity_b=torch.tensor([[0.0, 0.0, -1.0]] * n),
        base_height_m=torch.full((n,), 0.66),
        joint_pos_rad=z(n, 6),
        joint_vel=z(n, 6),
        joint_acc=z(n, 6),
        joint_torque=z(n, 6),
        actions=z(n, 6),
        last_actions=z(n, 6),
        commands=z(n, 3),
        foot_pos_b=torch.tensor([[[0.0, 0.11, -0.6], [0.0, -0.11, -0.6]]] * n),
        foot_height_m=z(n, 2),
        foot_vel_w=z(n, 2, 3),
        foot_force=z(n, 2),
        foot_contact=torch.zeros(n, 2, dtype=torch.bool),
        first_contact=torch.zeros(n, 2, dtype=torch.bool),
        air_time_s=z(n, 2),
        last_air_time_s=z(n, 2),
        last_swing_height_m=z(n, 2),
        reference_stance=torch.zeros(n, 2, dtype=torch.bool),
        foot_height_target_m=z(n, 2),
        num_collisions=torch.zeros(n, dtype=torch.long),
        base_lin_acc_xy=z(n, 2),
        last_base_lin_acc_xy=z(n, 2),
        terminated=torch.zeros(n, dtype=torch.bool),
        joint_pos_limits=torch.tensor([[-1.0, 1.0]] * 6),
    )
    base.update(over)
    return RewardInputs(**base)


P = RewardParams()


def close(a, b):
    torch.testing.assert_close(a, torch.tensor(b, dtype=torch.float32), atol=1e-5, rtol=1e-5)


def test_every_paper_row_has_a_function_and_weight():
    assert len(PAPER_WEIGHTS) == 25
    assert set(PAPER_WEIGHTS) <= set(REWARD_TERMS)
    assert PAPER_WEIGHTS["tracking_lin_vel"] == 7.5 and PAPER_WEIGHTS["unbalance_feet_air_time"] == -300


def test_tracking_lin_vel():
    s = make_inputs(
        commands=torch.tensor([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]),
        base_lin_vel_b=torch.tensor([[0.3, 0.1, 0.0], [0.0, 0.0, 0.0]]),
    )
    close(rw.tracking_lin_vel(s, P), [math.exp(-4 * (0.04 + 0.01)), 1.0])


def test_tracking_ang_vel():
    s = make_inputs(
        commands=torch.tensor([[0, 0, 0.5], [0, 0, 0.0]]),
        base_ang_vel_b=torch.tensor([[0, 0, 0.0], [0, 0, 1.0]]),
    )
    close(rw.tracking_ang_vel(s, P), [math.exp(-4 * 0.25), math.exp(-4)])


def test_lin_vel_z_and_ang_vel_xy():
    s = make_inputs(
        base_lin_vel_b=torch.tensor([[0, 0, 0.3], [1, 1, -2.0]]),
        base_ang_vel_b=torch.tensor([[0.1, 0.2, 9], [0, -1, 0]]),
    )
    close(rw.lin_vel_z(s, P), [0.09, 4.0])
    close(rw.ang_vel_xy(s, P), [0.05, 1.0])


def test_orientation_and_base_height():
    s = make_inputs(
        projected_gravity_b=torch.tensor([[0.6, 0.0, -0.8], [0, 0, -1.0]]),
        base_height_m=torch.tensor([0.60, 0.70]),
    )
    close(rw.orientation(s, P), [0.36, 0.0])
    close(rw.base_height(s, P), [0.06, 0.04])
    close(rw.base_height_sq(s, P), [0.0036, 0.0016])


def test_hip_position_uses_abad_joints():
    q = torch.tensor([[0.1, 0.5, 0.5, -0.2, 0.5, 0.5], [0, 0, 0, 0, 0, 0.0]])
    close(rw.hip_position(make_inputs(joint_pos_rad=q), P), [0.3, 0.0])


def test_effort_terms():
    tau = torch.tensor([[10.0, 0, 0, 0, 0, 80.0], [-75.0, 0, 0, 0, 0, 0]])
    s = make_inputs(
        joint_torque=tau,
        joint_acc=torch.full((2, 6), 10.0),
        actions=torch.ones(2, 6),
        last_actions=torch.tensor([[0.5] * 6, [1.0] * 6]),
    )
    close(rw.joint_torque(s, P), [6500.0, 5625.0])
    close(rw.torque_limits(s, P), [8.0, 3.0])  # soft limit 0.9 x 80 = 72 N m
    close(rw.joint_acc(s, P), [600.0, 600.0])
    close(rw.action_rate(s, P), [1.5, 0.0])


def test_joint_pos_limits():
    q = torch.tensor([[1.2, -1.5, 0, 0, 0, 0], [0.0] * 6])
    close(rw.joint_pos_limits(make_inputs(joint_pos_rad=q), P), [0.7, 0.0])


def test_feet_air_time_pays_at_touchdown_only_when_moving():
    s = make_inputs(
        first_contact=torch.tensor([[True, False], [True, True]]),
        air_time_s=torch.tensor([[0.2, 0.3], [0.05, 0.4]]),
        commands=torch.tensor([[0.5, 0, 0], [0.5, 0, 0]]),
    )
    # env0: left 0.2 - 0.1 = 0.1; env1: (0.05 - 0.1) + (min(0.4, 0.25) - 0.1) = -0.05 + 0.15
    close(rw.feet_air_time(s, P), [0.1, 0.1])
    s.commands = torch.zeros(2, 3)
    close(rw.feet_air_time(s, P), [0.0, 0.0])


def test_feet_contact_forces():
    s = make_inputs(foot_force=torch.tensor([[260.0, 100.0], [0.0, 300.0]]))
    close(rw.feet_contact_forces(s, P), [100.0, 2500.0])


def test_feet_distance_and_position_x():
    fp = torch.tensor([[[0.1, 0.05, -0.6], [-0.1, -0.05, -0.6]], [[0.0, 0.11, -0.6], [0.0, -0.11, -0.6]]])
    s = make_inputs(foot_pos_b=fp)
    close(rw.feet_distance(s, P), [(0.115 - 0.1) ** 2, 0.0])
    close(rw.feet_position_x(s, P), [0.2, 0.0])


def test_unbalance_terms_at_touchdown():
    s = make_inputs(
        first_contact=torch.tensor([[True, False], [False, False]]),
        last_swing_height_m=torch.tensor([[0.05, 0.03], [0.09, 0.0]]),
        last_air_time_s=torch.tensor([[0.25, 0.2], [0.3, 0.0]]),
    )
    close(rw.unbalance_feet_height(s, P), [0.02, 0.0])
    close(rw.unbalance_feet_air_time(s, P), [0.05, 0.0])


def test_target_feet_height_and_feet_velocity():
    s = make_inputs(
        foot_height_target_m=torch.tensor([[0.03, 0.0], [0.0, 0.0]]),
        foot_height_m=torch.tensor([[0.01, 0.02], [0.10, 0.04]]),
        foot_vel_w=torch.tensor([[[0, 0, -0.5], [0, 0, 0.2]], [[0, 0, 1.0], [0, 0, -0.3]]]),
    )
    close(rw.target_feet_height(s, P), [0.04, 0.14])
    close(rw.feet_velocity(s, P), [0.7, 0.3])  # env1 left foot is above 5 cm


def test_feet_contact_number():
    s = make_inputs(
        reference_stance=torch.tensor([[True, False], [True, False]]),
        foot_contact=torch.tensor([[True, False], [False, False]]),
    )
    close(rw.feet_contact_number(s, P), [2.0, 0.0])


def test_collision_survival_termination_smooth():
    s = make_inputs(
        num_collisions=torch.tensor([3, 0]),
        terminated=torch.tensor([True, False]),
        base_lin_acc_xy=torch.tensor([[3.0, 4.0], [1.0, 1.0]]),
        last_base_lin_acc_xy=torch.tensor([[0.0, 0.0], [1.0, 1.0]]),
    )
    close(rw.collision(s, P), [3.0, 0.0])
    close(rw.survival(s, P), [1.0, 1.0])
    close(rw.termination(s, P), [1.0, 0.0])
    close(rw.lin_vel_smooth(s, P), [5.0, 0.0])


@pytest.mark.parametrize("name", sorted(REWARD_TERMS))
def test_every_term_returns_one_value_per_env(name):
    out = REWARD_TERMS[name](make_inputs(), P)
    assert out.shape == (2,) and torch.isfinite(out).all()
