"""LimX's SDK (``limxsdk``) on both sides: the controller's link to a P1, and a simulated P1's link to it.

Facts this module is written to (``limxsdk`` 4.1.1, measured on loopback): ``ROBOT_TYPE`` must be set
or the SDK aborts the process, so it is checked first; ``Robot.init`` installs SIGINT/SIGTERM handlers
that end the process at once, so the caller's handlers are put back after it; the IMU quaternion
is (w, x, y, z); values travel as float32 and the SDK overwrites stamps, so ages are measured on
this process's monotonic clock at receipt; delivery is best effort (the watchdog tolerates gaps).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable

import numpy as np

from vmts.deploy.controller import Inputs, JointCommand
from vmts.errors import ConfigError

_STARTED = threading.Event()
"""Set once this process has started LimX's SDK (after which it must leave with ``os._exit``)."""


def sdk_started() -> bool:
    """Whether this process has started LimX's SDK."""
    return _STARTED.is_set()


JOY_START = (4, 3)
"""Buttons L1 + Y on LimX's joystick: start (``vmts deploy --start joystick`` waits for them)."""
JOY_STOP = (4, 2)
"""Buttons L1 + X: stop (damping)."""
JOY_TIMEOUT_S = 0.5
"""A remote silent this long sets the command to zero."""


def import_sdk():  # the SDK's modules
    """``(Robot, RobotType, datatypes)`` of limxsdk, after checking that it can run here.

    Raises:
        ConfigError: ``ROBOT_TYPE`` is unset, or limxsdk is not installed (one line each).
    """
    if not os.environ.get("ROBOT_TYPE"):
        raise ConfigError("ROBOT_TYPE is not set; LimX's SDK needs it (the P1: export ROBOT_TYPE=PF_P441C)")
    try:
        import limxsdk.datatypes as datatypes
        from limxsdk.robot.Robot import Robot
        from limxsdk.robot.RobotType import RobotType
    except ImportError as exc:
        raise ConfigError(f"limxsdk is not installed ({exc}); pip install -e '.[deploy]'") from exc
    return Robot, RobotType, datatypes


def _init_keeping_handlers(robot, ip: str) -> bool:
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    _STARTED.set()
    ok = robot.init(ip)
    for s, h in handlers.items():
        if h is not None:
            signal.signal(s, h)
    return bool(ok)


class LimxLink:
    """The controller's side: the latest state, IMU and joystick of a P1, and its joint commands.

    Args:
        robot_ip: The robot's address (127.0.0.1 for ``vmts sim-robot``).
        joint_names: The policy's joint order; a robot that reports another order is refused.
        joystick_ranges: The policy's command ranges (v_x, v_y m/s, yaw rate rad/s): a full stick
            deflection maps to the range's end on its side; None = no joystick. A remote silent for
            ``JOY_TIMEOUT_S`` sets the command to zero.
        log: Where a warning goes (a dict per record).

    Raises:
        ConfigError: the SDK cannot start or connect, or the robot's joints are not in the policy's order.
    """

    def __init__(
        self,
        robot_ip: str,
        joint_names: tuple[str, ...],
        joystick_ranges: tuple[tuple[float, float], ...] | None = None,
        log: Callable[[dict], None] | None = None,
    ) -> None:
        robot_cls, robot_type, self.types = import_sdk()
        self.robot = robot_cls(robot_type.PointFoot)
        if not _init_keeping_handlers(self.robot, robot_ip):
            raise ConfigError(f"LimX SDK: cannot connect to the robot at {robot_ip!r}")
        names = list(self.robot.getMotorNames() or [])
        if names and [n.removesuffix("_Joint") for n in names] != list(joint_names):  # LimX: "abad_L_Joint"
            raise ConfigError(f"the robot's joints are {names}, the policy's {list(joint_names)}: refusing to drive it")
        if not names and log is not None:
            log({"warning": "the robot reports no joint names: the joint order is taken as the policy's"})
        self.n = len(joint_names)
        self.lock = threading.Lock()
        self.x = Inputs()
        self.joystick_ranges = joystick_ranges
        self.joy_t: float | None = None
        self.start_pressed = False
        self.robot.subscribeRobotState(self._on_state)
        self.robot.subscribeImuData(self._on_imu)
        if joystick_ranges is not None:
            self.robot.subscribeSensorJoy(self._on_joy)

    def _on_state(self, s) -> None:
        q, dq = np.asarray(s.q, dtype=np.float64), np.asarray(s.dq, dtype=np.float64)
        if q.shape != (self.n,) or dq.shape != (self.n,):
            q = dq = np.full(self.n, np.nan)  # a malformed state reads as non-finite: damping
        with self.lock:
            self.x.q, self.x.dq, self.x.state_t = q, dq, time.monotonic()

    def _on_imu(self, m) -> None:
        quat, gyro = np.asarray(m.quat, dtype=np.float64), np.asarray(m.gyro, dtype=np.float64)
        if quat.shape != (4,) or gyro.shape != (3,):
            quat, gyro = np.full(4, np.nan), np.full(3, np.nan)  # malformed: reads as non-finite, damping
        with self.lock:
            self.x.quat_wxyz, self.x.gyro, self.x.imu_t = quat, gyro, time.monotonic()

    def _on_joy(self, j) -> None:
        axes, buttons = list(j.axes), list(j.buttons)
        with self.lock:
            if len(axes) >= 3:  # LimX's mapping: axes 1 forward, 0 left, 2 yaw; each in [-1, 1]
                a = np.nan_to_num(np.clip(np.asarray(axes[:3], dtype=np.float64), -1.0, 1.0))
                stick = (a[1], a[0], a[2])
                self.x.command = np.array(
                    [v * (hi if v > 0 else -lo) for v, (lo, hi) in zip(stick, self.joystick_ranges or (), strict=True)]
                )
                self.joy_t = time.monotonic()
            if len(buttons) > max(JOY_STOP) and all(buttons[b] == 1 for b in JOY_STOP):
                self.x.stop = "joystick stop (L1 + X)"
            if len(buttons) > max(JOY_START) and all(buttons[b] == 1 for b in JOY_START):
                self.start_pressed = True

    def inputs(self) -> Inputs:
        """A copy of the latest inputs."""
        with self.lock:
            x = self.x
            if self.joystick_ranges is not None and (
                self.joy_t is None or time.monotonic() - self.joy_t > JOY_TIMEOUT_S
            ):
                x.command = np.zeros(3)  # a silent remote: stand still
            depth = (x.depth_m, x.depth_t)
            return Inputs(x.q, x.dq, x.state_t, x.quat_wxyz, x.gyro, x.imu_t, *depth, x.command.copy(), x.stop)

    def set(self, **fields: object) -> None:
        """Set inputs from elsewhere (depth frames, keyboard or fixed commands, stop requests)."""
        with self.lock:
            for k, v in fields.items():
                setattr(self.x, k, v)

    def publish(self, cmd: JointCommand) -> None:
        """One RobotCmd (mode 0 on every joint)."""
        c = self.types.RobotCmd()
        c.mode = [0] * self.n
        c.q, c.dq, c.tau = cmd.q.tolist(), cmd.dq.tolist(), cmd.tau.tolist()
        c.Kp, c.Kd = cmd.kp.tolist(), cmd.kd.tolist()
        self.robot.publishRobotCmd(c)


class LimxSimSide:
    """The simulator's side: commands from the controller, state and IMU to it.

    Raises:
        ConfigError: the SDK cannot start.
    """

    def __init__(self, joint_names: tuple[str, ...]) -> None:
        robot_cls, robot_type, self.types = import_sdk()
        self.robot = robot_cls(robot_type.PointFoot, True)
        if not _init_keeping_handlers(self.robot, "127.0.0.1"):
            raise ConfigError("LimX SDK: the simulator side cannot start on 127.0.0.1")
        self.names = list(joint_names)
        self.lock = threading.Lock()
        self.cmd: tuple | None = None
        self.cmd_t: float | None = None
        self.robot.subscribeRobotCmdForSim(self._on_cmd)

    def _on_cmd(self, c) -> None:
        cmd = tuple(np.asarray(v, dtype=np.float64) for v in (c.q, c.dq, c.tau, c.Kp, c.Kd))
        if all(v.shape == (len(self.names),) for v in cmd):
            with self.lock:
                self.cmd, self.cmd_t = cmd, time.monotonic()

    def latest_command(self) -> tuple[tuple | None, float | None]:
        """(q, dq, tau, kp, kd) of the last command and its arrival time, or (None, None)."""
        with self.lock:
            return self.cmd, self.cmd_t

    def publish(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, quat_wxyz, gyro, acc) -> None:
        """One joint state and one IMU message."""
        s = self.types.RobotState()
        s.q, s.dq, s.tau, s.motor_names = q.tolist(), dq.tolist(), tau.tolist(), self.names
        self.robot.publishRobotStateForSim(s)
        m = self.types.ImuData()
        m.quat, m.gyro, m.acc = list(map(float, quat_wxyz)), list(map(float, gyro)), list(map(float, acc))
        self.robot.publishImuDataForSim(m)
