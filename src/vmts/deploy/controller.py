"""The deploy controller: a state machine from "waiting" to "walking" and, on any failed check, to damping.

It knows the robot only through a :class:`RobotLink` (LimX's SDK in :mod:`vmts.deploy.limx`, a fake
in the tests) and its inputs only through their latest values and ages, so the same logic runs on
the P1, on a simulated P1 behind the SDK, and in unit tests. One :meth:`Controller.tick` per SDK
period (2 ms on the P1):

- ``wait``: nothing is sent until joint state and IMU (and depth, for a vision policy) have
  arrived and every check of :func:`vmts.deploy.safety.check_inputs` passes;
- ``stand``: the targets go from the measured pose to the default pose over ``stand_s`` at the
  stand gains (the robot hangs in a gantry or is held);
- ``walk``: the policy runner (:class:`vmts.deploy.runner.PolicyRunner`) every control period,
  its targets clipped to the joint and torque limits at each tick (:func:`vmts.deploy.safety.clip_targets`);
- ``damp``: Kp 0, Kd ``damping_kd`` on every joint, for good: a failed check (non-finite input,
  stale state or depth, tilt, low base), an exception of the policy, or a stop request.

Every transition is logged with its time and reason.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, cast

import mujoco
import numpy as np

from vmts.deploy.runner import PolicyRunner, RobotState
from vmts.deploy.safety import SafetyCfg, check_inputs, clip_targets


@dataclass
class JointCommand:
    """One command to the joint drives: tau = kp (q - q_meas) + kd (dq - dq_meas) + tau_ff, per joint."""

    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    kp: np.ndarray
    kd: np.ndarray


@dataclass
class Inputs:
    """The latest inputs and the monotonic time (s) each arrived (None: never)."""

    q: np.ndarray | None = None
    dq: np.ndarray | None = None
    state_t: float | None = None
    quat_wxyz: np.ndarray | None = None
    gyro: np.ndarray | None = None
    imu_t: float | None = None
    depth_m: np.ndarray | None = None
    """[H, W] on the policy's pinhole (metres, 0 = no return)."""
    depth_t: float | None = None
    command: np.ndarray = field(default_factory=lambda: np.zeros(3))
    stop: str | None = None
    """A stop request (Ctrl-C, SIGTERM, the joystick), with its reason."""


class RobotLink(Protocol):
    """What the controller needs of the robot: the latest inputs and a way to command the joints."""

    def inputs(self) -> Inputs:
        """The latest inputs (copies)."""
        ...

    def publish(self, cmd: JointCommand) -> None:
        """Send one joint command."""
        ...


class LegKinematics:
    """Base height over the lowest foot from the IMU orientation and the joint angles (the P1's MJCF)."""

    def __init__(self, joint_names: tuple[str, ...], robot: str = "p1") -> None:
        from vmts.robots.p1 import FOOT_NAMES, FOOT_RADIUS_M, load_robot_spec

        self.model = load_robot_spec(robot).compile()
        self.data = mujoco.MjData(self.model)
        self.adr = [self.model.joint(j).qposadr[0] for j in joint_names]
        self.feet = [self.model.site(f).id for f in FOOT_NAMES]
        self.radius = FOOT_RADIUS_M

    def base_height(self, quat_wxyz: np.ndarray, q: np.ndarray) -> float:
        """Height (m) of the base origin over the bottom of the lowest foot."""
        d = self.data
        d.qpos[:3] = 0.0
        d.qpos[3:7] = quat_wxyz
        d.qpos[self.adr] = q
        mujoco.mj_kinematics(self.model, d)
        return float(-min(d.site_xpos[f][2] for f in self.feet) + self.radius)


class Controller:
    """The deploy state machine (module docstring).

    Args:
        runner: The policy.
        link: The robot.
        safety: Bounds.
        log: Called with each transition's record (a dict); default: one JSON line on stdout.
        clock: Monotonic time (s).
        armed: Whether the operator has started the controller (e.g. the joystick's L1 + Y); the
            controller waits in ``wait`` until it is. Default: always.
    """

    def __init__(
        self,
        runner: PolicyRunner,
        link: RobotLink,
        safety: SafetyCfg | None = None,
        log: Callable[[dict], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
        armed: Callable[[], bool] | None = None,
    ) -> None:
        self.runner, self.link = runner, link
        self.armed = armed or (lambda: True)
        self.safety = (safety or SafetyCfg()).check()
        self.log = log or (lambda rec: print(json.dumps(rec), flush=True))
        self.clock = clock
        m = runner.meta
        self.default_q = np.asarray(m.default_joint_pos_rad, dtype=np.float64)
        self.limits = np.asarray(m.joint_limits_rad, dtype=np.float64)
        self.kinematics = LegKinematics(m.joint_names)
        self.mode = "wait"
        self.mode_t = clock()
        self.stand_from: np.ndarray | None = None
        self.target = self.default_q.copy()
        self.next_policy_t = 0.0
        self.policy_steps = 0
        self.reason: str | None = None
        waiting = "state, IMU" + (", depth" if m.depth else "")
        self.log({"t": 0.0, "mode": "wait", "reason": f"started: waiting for {waiting}"})

    # ------------------------------------------------------------------ helpers
    def _transition(self, mode: str, reason: str) -> None:
        now = self.clock()
        self.log({"t": round(now - self.mode_t, 4), "from": self.mode, "mode": mode, "reason": reason})
        self.mode, self.mode_t, self.reason = mode, now, reason

    def damp(self, reason: str) -> None:
        """Go to damping now, for good (the deploy loop calls it on an error outside :meth:`tick`)."""
        if self.mode != "damp":
            self._transition("damp", reason)

    def _damping(self, n: int) -> JointCommand:
        z = np.zeros(n)
        return JointCommand(z.copy(), z.copy(), z.copy(), z.copy(), np.full(n, self.safety.damping_kd))

    def _check(self, x: Inputs, now: float) -> str | None:
        missing = [k for k, v in (("state", x.state_t), ("IMU", x.imu_t)) if v is None]
        if self.runner.meta.depth is not None and x.depth_t is None:
            missing.append("depth")
        if missing:
            return "waiting for " + ", ".join(missing)
        if self.mode == "wait" and not self.armed():
            return "waiting for the operator's start"
        # every input below has arrived (checked above): the state's arrays with its time, the IMU's with its
        q, dq, quat = cast(np.ndarray, x.q), cast(np.ndarray, x.dq), cast(np.ndarray, x.quat_wxyz)
        values = {"joint position": q, "joint velocity": dq, "IMU quaternion": quat, "gyro": cast(np.ndarray, x.gyro)}
        values["command"] = x.command
        ages = {"state": now - cast(float, x.state_t), "imu": now - cast(float, x.imu_t)}
        if self.runner.meta.depth is not None:
            depth = cast(np.ndarray, x.depth_m)
            values["depth"] = np.nan_to_num(depth, nan=0.0, posinf=0.0)  # no return is fine, NaN pixels too
            ages["depth"] = now - cast(float, x.depth_t)
        try:
            height = self.kinematics.base_height(quat, q) if np.isfinite(quat).all() else None
        except ValueError:
            height = None
        return check_inputs(self.safety, values, ages, quat, height)

    # ------------------------------------------------------------------ one period
    def tick(self) -> JointCommand | None:
        """One SDK period: check, advance the state machine, publish (nothing while waiting)."""
        now = self.clock()
        x = self.link.inputs()
        n = len(self.default_q)
        if self.mode == "damp":
            cmd = self._damping(n)
            self.link.publish(cmd)
            return cmd
        if x.stop:
            self._transition("damp", x.stop)
            return self.tick()
        try:
            problem = self._check(x, now)
        except Exception as exc:  # a malformed input: stop, never drive on it
            problem = f"bad input: {type(exc).__name__}: {exc}"
        if self.mode == "wait":
            if problem is not None:
                return None  # nothing moves before every check has passed
            self.stand_from = np.asarray(x.q, dtype=np.float64).copy()
            self._transition("stand", "every check passed")
        elif problem is not None:
            self._transition("damp", problem)
            return self.tick()
        s = self.safety
        if self.mode == "stand":
            a = min(1.0, (now - self.mode_t) / s.stand_s)
            target = (1 - a) * cast(np.ndarray, self.stand_from) + a * self.default_q  # set on entering stand
            q, dq = np.asarray(x.q, dtype=np.float64), np.asarray(x.dq, dtype=np.float64)
            target = clip_targets(target, q, dq, s.stand_kp, s.stand_kd, self.runner.meta.effort_limit_n_m, self.limits)
            cmd = JointCommand(target, np.zeros(n), np.zeros(n), np.full(n, s.stand_kp), np.full(n, s.stand_kd))
            self.link.publish(cmd)
            if a >= 1.0:
                self._transition("walk", f"stood up in {s.stand_s:.1f} s")
                self.runner.reset()
                self.next_policy_t = now
            return cmd
        m = self.runner.meta
        q, dq = np.asarray(x.q, dtype=np.float64), np.asarray(x.dq, dtype=np.float64)
        if now >= self.next_policy_t:
            state = RobotState(q, dq, np.asarray(x.quat_wxyz), np.asarray(x.gyro), np.asarray(x.command))
            try:
                self.target = self.runner.step(state, x.depth_m if self.runner.needs_depth else None).astype(np.float64)
            except Exception as exc:  # the policy failed: stop the robot, then let the caller see it
                self._transition("damp", f"policy error: {type(exc).__name__}: {exc}")
                return self.tick()
            self.policy_steps += 1
            self.next_policy_t += m.control_dt_s
            if self.next_policy_t < now:  # fell behind: keep the period, drop the missed steps
                self.next_policy_t = now + m.control_dt_s
        target = clip_targets(self.target, q, dq, m.kp, m.kd, m.effort_limit_n_m, self.limits)
        if not np.isfinite(target).all():  # never send a target that is not a number
            self._transition("damp", f"non-finite joint target {target.tolist()}")
            return self.tick()
        cmd = JointCommand(target, np.zeros(n), np.zeros(n), np.full(n, m.kp), np.full(n, m.kd))
        self.link.publish(cmd)
        return cmd
