"""The deploy controller and its safety rules, on a fake robot link and a fake clock."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vmts.cli import main
from vmts.deploy.controller import Controller, Inputs, JointCommand, LegKinematics
from vmts.deploy.runner import PolicyRunner
from vmts.deploy.safety import SafetyCfg, check_inputs, clip_targets, tilt_rad
from vmts.robots.p1 import P1

UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])


class FakeLink:
    """Inputs set by the test; published commands recorded with the clock's time."""

    def __init__(self, clock) -> None:
        self.x, self.sent, self.clock = Inputs(), [], clock

    def inputs(self) -> Inputs:
        return self.x

    def publish(self, cmd: JointCommand) -> None:
        self.sent.append((self.clock(), cmd))


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _fresh(link: FakeLink, t: float, q: np.ndarray | None = None) -> None:
    x = link.x
    x.q, x.dq, x.state_t = (np.zeros(6) if q is None else q), np.zeros(6), t
    x.quat_wxyz, x.gyro, x.imu_t = UPRIGHT.copy(), np.zeros(3), t


def _controller(policy_exports, method: str = "blind"):
    clock = Clock()
    link = FakeLink(clock)
    records = []
    c = Controller(PolicyRunner(policy_exports[method][1]), link, SafetyCfg(), log=records.append, clock=clock)
    return c, link, clock, records


def _run(c: Controller, link: FakeLink, clock: Clock, seconds: float, fresh: bool = True) -> None:
    for _ in range(round(seconds / 0.002)):
        clock.t += 0.002
        if fresh:
            _fresh(link, clock.t, link.x.q)
        c.tick()


def test_clip_targets_hand_values():
    limits = np.array([[-1.0, 1.0], [-1.0, 1.0]])
    q, dq = np.array([0.0, 0.5]), np.array([0.0, 2.0])
    # kp 40, kd 2, effort 80: q* in [q + (2 dq - 80) / 40, q + (2 dq + 80) / 40] = [-2, 2], [-1.4, 2.6]
    out = clip_targets(np.array([3.0, -3.0]), q, dq, 40.0, 2.0, 80.0, limits)
    np.testing.assert_allclose(out, [1.0, -1.0])  # the joint limits first
    out = clip_targets(np.array([0.9, -0.9]), q, dq, 40.0, 2.0, 10.0, limits)  # effort 10: [-0.25, 0.25], [0.35, 0.85]
    np.testing.assert_allclose(out, [0.25, 0.35])
    assert abs(40 * (out[1] - q[1]) - 2 * dq[1]) <= 10 + 1e-9


def test_check_inputs_names_each_reason():
    cfg = SafetyCfg()
    ok = {"q": np.zeros(6)}
    assert check_inputs(cfg, ok, {"state": 0.01}, UPRIGHT, 0.6) is None
    assert check_inputs(cfg, {"q": np.array([0.0, np.nan])}, {}, UPRIGHT, 0.6) == "non-finite q"
    assert check_inputs(cfg, ok, {"state": 0.2}, UPRIGHT, 0.6).startswith("stale state (200 ms > 40 ms)")
    assert check_inputs(cfg, ok, {"depth": 0.2}, UPRIGHT, 0.6) is None  # depth may be 0.5 s old
    c, s = math.cos(0.45), math.sin(0.45)  # 0.9 rad about x
    assert check_inputs(cfg, ok, {}, np.array([c, s, 0, 0]), 0.6) == "tilt 0.90 rad > 0.80"
    assert tilt_rad(np.array([c, s, 0, 0])) == pytest.approx(0.9)
    assert check_inputs(cfg, ok, {}, UPRIGHT, 0.2) == "base height 0.20 m < 0.30"
    with pytest.raises(ValueError, match="safety.max_state_age_s"):
        SafetyCfg(max_state_age_s=0).check()


def test_leg_kinematics_base_height_at_the_zero_pose():
    k = LegKinematics(P1.joint_names)
    assert k.base_height(UPRIGHT, np.zeros(6)) == pytest.approx(P1.zero_pose_base_height_m, abs=0.01)


def test_nothing_moves_before_every_input_has_passed_then_stand_then_walk(policy_exports):
    c, link, clock, records = _controller(policy_exports)
    for _ in range(10):
        clock.t += 0.002
        assert c.tick() is None  # no state, no IMU yet: nothing sent
    link.x.q, link.x.dq, link.x.state_t = np.zeros(6), np.full(6, np.nan), clock.t  # a bad state: still nothing
    clock.t += 0.002
    assert c.tick() is None and not link.sent and c.mode == "wait"
    q0 = np.full(6, 0.2)
    _fresh(link, clock.t, q0)
    clock.t += 0.002
    first = c.tick()
    assert c.mode == "stand" and np.allclose(first.q, q0, atol=0.01) and (first.kp == 42.0).all()
    _run(c, link, clock, 1.01)
    assert c.mode == "walk" and [r["mode"] for r in records] == ["wait", "stand", "walk"]
    _run(c, link, clock, 0.2)
    assert c.policy_steps == pytest.approx(10, abs=1)  # 50 Hz
    assert (link.sent[-1][1].kp == P1.kp_n_per_rad).all()


def test_watchdog_damps_within_50_ms_of_the_last_state(policy_exports):
    c, link, clock, records = _controller(policy_exports)
    _fresh(link, clock.t)
    _run(c, link, clock, 1.5)
    last_state = link.x.state_t
    _run(c, link, clock, 0.2, fresh=False)  # the simulator stops
    damped = next(t for t, cmd in link.sent if t > last_state and (cmd.kp == 0).all())
    assert damped - last_state <= 0.050
    assert records[-1]["mode"] == "damp" and records[-1]["reason"].startswith("stale state")
    assert (link.sent[-1][1].kd == 1.0).all() and c.mode == "damp"
    _fresh(link, clock.t)
    _run(c, link, clock, 0.1)
    assert c.mode == "damp"  # damping is for good


@pytest.mark.parametrize(("field", "reason"), [("q", "non-finite joint position"), ("gyro", "non-finite gyro")])
def test_a_nan_input_damps_at_the_next_tick(policy_exports, field, reason):
    c, link, clock, records = _controller(policy_exports)
    _fresh(link, clock.t)
    _run(c, link, clock, 1.2)
    assert c.mode == "walk"
    clock.t += 0.002
    _fresh(link, clock.t)
    getattr(link.x, field)[0] = np.nan
    cmd = c.tick()
    assert c.mode == "damp" and records[-1]["reason"] == reason and (cmd.kp == 0).all()


def test_a_vision_policy_waits_for_its_depth_frame(policy_exports):
    c, link, clock, records = _controller(policy_exports, "vmts_student")
    _fresh(link, clock.t)
    _run(c, link, clock, 0.1)
    assert c.mode == "wait" and not link.sent
    h, w = c.runner.meta.depth.intrinsics.height, c.runner.meta.depth.intrinsics.width
    link.x.depth_m, link.x.depth_t = np.ones((h, w), dtype=np.float32), clock.t
    _run(c, link, clock, 0.002)
    assert c.mode == "stand"
    _run(c, link, clock, 1.0)  # the frame is never refreshed: stale after 0.5 s
    assert c.mode == "damp" and records[-1]["reason"].startswith("stale depth")


def test_deploy_refuses_bad_setups_in_one_line_before_connecting(policy_exports, tmp_path, monkeypatch, capsys):
    import json

    _, folder = policy_exports["blind"]
    monkeypatch.delenv("ROBOT_TYPE", raising=False)
    assert main(["deploy", "--policy", str(folder), "--depth-source", "none", "--command-source", "fixed"]) == 2
    assert "ROBOT_TYPE is not set" in capsys.readouterr().err
    monkeypatch.setenv("ROBOT_TYPE", "PF_P441C")
    monkeypatch.setitem(__import__("sys").modules, "limxsdk", None)  # as if it were not installed
    assert main(["deploy", "--policy", str(folder), "--depth-source", "none", "--command-source", "fixed"]) == 2
    assert "limxsdk is not installed" in capsys.readouterr().err
    assert main(["deploy", "--policy", str(folder), "--depth-source", "realsense"]) == 2
    assert "is blind: pass --depth-source none" in capsys.readouterr().err
    assert main(["deploy", "--policy", str(folder), "--depth-source", "none", "--command", "3", "0", "0"]) == 2
    assert "outside the policy's trained range" in capsys.readouterr().err
    _, student = policy_exports["vmts_student"]
    assert main(["deploy", "--policy", str(student), "--depth-source", "realsense", "--command-source", "fixed"]) == 2
    err = capsys.readouterr().err  # this machine has no D435i (or no pyrealsense2)
    assert "no RealSense camera is connected" in err or "pyrealsense2 cannot be imported" in err
    assert main(["deploy", "--policy", str(student), "--depth-source", "sim", "--command-source", "fixed"]) == 2
    assert "no depth camera at shared memory" in capsys.readouterr().err
    raw = json.loads((folder / "policy.json").read_text())
    raw["robot"]["joint_names"] = ["abad_R", "hip_R", "knee_R", "abad_L", "hip_L", "knee_L"]
    (tmp_path / "policy.json").write_text(json.dumps(raw))
    (tmp_path / "policy.onnx").write_bytes((folder / "policy.onnx").read_bytes())
    assert main(["deploy", "--policy", str(tmp_path), "--depth-source", "none"]) == 2
    err = capsys.readouterr().err
    assert "robot.joint_names" in err and len(err.strip().splitlines()) == 1


def test_a_non_finite_target_or_a_malformed_input_damps(policy_exports, monkeypatch):
    c, link, clock, records = _controller(policy_exports)
    _fresh(link, clock.t)
    _run(c, link, clock, 1.2)
    monkeypatch.setattr(c.runner, "step", lambda *a: np.full(6, np.nan))
    c.next_policy_t = 0.0
    clock.t += 0.002
    _fresh(link, clock.t)
    cmd = c.tick()
    assert c.mode == "damp" and records[-1]["reason"].startswith("non-finite joint target") and (cmd.kp == 0).all()
    c, link, clock, records = _controller(policy_exports)
    _fresh(link, clock.t)
    _run(c, link, clock, 1.2)
    clock.t += 0.002
    _fresh(link, clock.t)
    link.x.quat_wxyz = np.zeros(3)  # three numbers where four belong
    c.tick()
    assert c.mode == "damp" and records[-1]["reason"].startswith("bad input")


def test_the_operator_start_gates_the_stand(policy_exports):
    clock = Clock()
    link = FakeLink(clock)
    pressed = []
    c = Controller(
        PolicyRunner(policy_exports["blind"][1]), link, log=lambda r: None, clock=clock, armed=lambda: bool(pressed)
    )
    _fresh(link, clock.t)
    _run(c, link, clock, 0.2)
    assert c.mode == "wait" and not link.sent
    pressed.append(True)
    _run(c, link, clock, 0.01)
    assert c.mode == "stand"
