"""``vmts deploy``: an exported policy on the P1 through LimX's SDK, with its depth camera and the safety layer.

The loop runs at the SDK's period (2 ms) and calls the controller (:class:`vmts.deploy.controller.Controller`:
wait -> stand -> walk, damping on any failed check) once per period; the policy runs every control
period inside it. Commands come from LimX's joystick (its axes scaled to the policy's command ranges;
L1 + X stops), the keyboard (w/s forward/back, a/d left/right, q/e turn, space zero, x stop) or a fixed
value. Depth comes from a D435i (:mod:`vmts.deploy.realsense`), from ``vmts sim-robot`` over shared
memory (``sim``), or nowhere for a blind policy; each frame is reprojected onto the policy's pinhole
(:func:`vmts.deploy.depth.resample_depth`) and its age is checked by the watchdog. Ctrl-C or SIGTERM:
damping, then exit once the damping command has been sent for ``stop_hold_s``. Every transition goes
to stdout and to the JSON-lines log; at exit the log gets the loop's latency percentiles.
"""

from __future__ import annotations

import json
import os
import select
import signal
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import cast

import numpy as np

from vmts.deploy.controller import Controller
from vmts.deploy.depth import resample_depth
from vmts.deploy.metadata import DepthSpec
from vmts.deploy.runner import PolicyRunner
from vmts.deploy.safety import SafetyCfg
from vmts.errors import ConfigError
from vmts.outputs import check_folder

COMMAND_SOURCES = ("joystick", "keyboard", "fixed")
DEPTH_SOURCES = ("realsense", "sim", "none")
LOOP_DT_S = 0.002
"""The SDK's period: joint commands at 500 Hz (LimX's controller's rate)."""


@dataclass
class DeployCfg:
    """``vmts deploy``: run an exported student, PIE or Blind policy on a P1 (or ``vmts sim-robot``)."""

    policy: str
    """Export folder (``policy.onnx`` + ``policy.json``)."""
    robot_ip: str = "127.0.0.1"
    """The robot's address (LimX's default on the robot's network: 10.192.1.2; 127.0.0.1 for sim-robot)."""
    command_source: str = "joystick"
    """``joystick`` (LimX's remote), ``keyboard`` (this terminal) or ``fixed`` (``--command``)."""
    command: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The fixed command: v_x, v_y (m/s), yaw rate (rad/s), inside the policy's command ranges."""
    depth_source: str = "realsense"
    """``realsense`` (a D435i), ``sim`` (``vmts sim-robot``'s camera) or ``none`` (a blind policy)."""
    start: str = "auto"
    """``auto``: stand up once every check passes; ``joystick``: also wait for L1 + Y on LimX's remote."""
    duration_s: float = 0.0
    """Stop (damping, exit) after this long (0 = until Ctrl-C or the joystick's stop)."""
    stop_hold_s: float = 0.5
    """Damping is sent this long before the process exits."""
    log: str = ""
    """JSON-lines log (empty: ``logs/deploy/<time>.jsonl``)."""
    safety: SafetyCfg = field(default_factory=SafetyCfg)


def check_deploy_cfg(cfg: DeployCfg, runner: PolicyRunner) -> None:
    """Raise ``ValueError`` naming a bad option, before anything connects to the robot."""
    if cfg.command_source not in COMMAND_SOURCES:
        raise ConfigError(f"--command-source {cfg.command_source!r}: expected one of {list(COMMAND_SOURCES)}")
    if cfg.start not in ("auto", "joystick"):
        raise ConfigError(f"--start {cfg.start!r}: expected auto or joystick")
    if cfg.start == "joystick" and cfg.command_source != "joystick":
        raise ConfigError("--start joystick needs --command-source joystick (the remote that starts it)")
    if cfg.depth_source not in DEPTH_SOURCES:
        raise ConfigError(f"--depth-source {cfg.depth_source!r}: expected one of {list(DEPTH_SOURCES)}")
    m = runner.meta
    if m.depth is not None and cfg.depth_source == "none":
        raise ConfigError(f"{m.method} reads a depth camera: --depth-source must be realsense or sim, not none")
    if m.depth is None and cfg.depth_source != "none":
        raise ConfigError(f"{m.method} is blind: pass --depth-source none")
    for k, (lo, hi), v in zip(("v_x", "v_y", "yaw rate"), m.command_ranges.values(), cfg.command, strict=True):
        if not lo <= v <= hi:
            raise ConfigError(f"--command {k} {v} is outside the policy's trained range [{lo}, {hi}]")
    if cfg.duration_s < 0 or cfg.stop_hold_s < 0:
        raise ConfigError(f"--duration-s {cfg.duration_s} and --stop-hold-s {cfg.stop_hold_s} must be >= 0")
    if cfg.command_source == "keyboard" and not sys.stdin.isatty():
        raise ConfigError("--command-source keyboard needs a terminal on stdin")
    cfg.safety.check()


class _Keyboard:
    """w/s, a/d, q/e change the command by a tenth of its range; space zeroes it; x stops."""

    def __init__(self, link, ranges: dict) -> None:
        import termios
        import tty

        self.link, self.steps = link, [0.1 * (hi - lo) for lo, hi in ranges.values()]
        self.ranges = list(ranges.values())
        self.fd = sys.stdin.fileno()
        self.saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        self.cmd = np.zeros(3)
        threading.Thread(target=self._run, daemon=True).start()

    def _run(self) -> None:
        keys = {"w": (0, 1), "s": (0, -1), "a": (1, 1), "d": (1, -1), "q": (2, 1), "e": (2, -1)}
        while True:
            if not select.select([sys.stdin], [], [], 0.1)[0]:
                continue
            ch = sys.stdin.read(1)
            if ch == "x":
                self.link.set(stop="keyboard stop (x)")
            elif ch == " ":
                self.cmd[:] = 0.0
            elif ch in keys:
                i, sign = keys[ch]
                lo, hi = self.ranges[i]
                self.cmd[i] = float(np.clip(self.cmd[i] + sign * self.steps[i], lo, hi))
            self.link.set(command=self.cmd.copy())

    def close(self) -> None:
        import termios

        termios.tcsetattr(self.fd, termios.TCSADRAIN, self.saved)


class _Log:
    """Transitions to stdout and to the JSON-lines file."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.file = path.open("a")
        self.path = path

    def __call__(self, rec: dict) -> None:
        rec = {"wall": datetime.now().isoformat(timespec="milliseconds"), **rec}
        line = json.dumps(rec)
        print(f"deploy: {line}", flush=True)
        self.file.write(line + "\n")
        self.file.flush()


def deploy(cfg: DeployCfg) -> dict:
    """Run until the duration, a stop request or a signal; the loop's latency summary."""
    from vmts.deploy.limx import LimxLink

    runner = PolicyRunner(cfg.policy)  # a policy.json of another joint order fails here: nothing has connected
    check_deploy_cfg(cfg, runner)
    log_path = Path(cfg.log) if cfg.log else Path("logs") / "deploy" / f"{datetime.now():%Y-%m-%d_%H-%M-%S}.jsonl"
    check_folder(log_path.parent, "--log")
    log = _Log(log_path)
    m = runner.meta
    camera = _camera(cfg, m)  # a missing camera stops here, before the SDK starts
    ranges = tuple(m.command_ranges.values())
    try:
        link = LimxLink(cfg.robot_ip, m.joint_names, ranges if cfg.command_source == "joystick" else None, log)
    except BaseException:
        if camera is not None:
            camera.close()
        raise
    if cfg.command_source == "fixed":
        link.set(command=np.asarray(cfg.command, dtype=np.float64))
    keyboard = _Keyboard(link, m.command_ranges) if cfg.command_source == "keyboard" else None

    stop_signal: list[str] = []  # the handler only records: taking the link's lock there could deadlock

    def on_signal(sig: int, _frame: object) -> None:
        stop_signal.append(signal.Signals(sig).name)

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, on_signal)
    armed = (lambda: link.start_pressed) if cfg.start == "joystick" else None
    controller = Controller(runner, link, cfg.safety, log=log, armed=armed)
    failure: BaseException | None = None
    t0 = time.monotonic()
    # latency samples of the last ~3 min of ticks (bounded: a deployment may run for hours)
    work, policy_work, ages = (deque(maxlen=100_000) for _ in range(3))
    ticks, stopped_at, last_frame_t = 0, None, None
    try:
        while True:
            now = time.monotonic()
            if stop_signal and controller.mode != "damp":
                link.set(stop=f"signal {stop_signal[0]}")
            if cfg.duration_s and now - t0 >= cfg.duration_s and controller.mode != "damp":
                link.set(stop=f"duration {cfg.duration_s:.1f} s reached")
            steps = controller.policy_steps
            t_in = time.perf_counter()
            try:
                if camera is not None:
                    got = camera.latest()
                    if got is not None and got[1] != last_frame_t:
                        frame, last_frame_t = got
                        spec = cast(DepthSpec, m.depth)  # a camera is opened only for a vision policy
                        policy_k = spec.intrinsics
                        link.set(depth_m=resample_depth(frame, camera.intrinsics, policy_k), depth_t=last_frame_t)
                sent = controller.tick()
            except Exception as exc:  # anything unforeseen: damping first, the error after
                failure = failure or exc
                controller.damp(f"error: {type(exc).__name__}: {exc}")
                sent = controller.tick()
            dt = time.perf_counter() - t_in
            (policy_work if controller.policy_steps > steps else work).append(dt)
            state_t = link.inputs().state_t
            if sent is not None and state_t is not None and controller.mode == "walk":
                ages.append(time.monotonic() - state_t)  # state received -> command published
            ticks += 1
            if controller.mode == "damp":
                stopped_at = stopped_at or now
                if now - stopped_at >= cfg.stop_hold_s:
                    break
            time.sleep(max(0.0, t0 + ticks * LOOP_DT_S - time.monotonic()))
    finally:
        if keyboard is not None:
            keyboard.close()
        if camera is not None:
            camera.close()
    if failure is not None:
        raise ConfigError(f"stopped in damping after an error: {type(failure).__name__}: {failure}") from failure
    summary = {
        "event": "exit",
        "reason": controller.reason,
        "ticks": ticks,
        "policy_steps": controller.policy_steps,
        "tick_ms_p50": _ms(work, 50),
        "tick_ms_p99": _ms(work, 99),
        "policy_tick_ms_p50": _ms(policy_work, 50),
        "policy_tick_ms_p99": _ms(policy_work, 99),
        "state_to_command_ms_p50": _ms(ages, 50),
        "state_to_command_ms_p99": _ms(ages, 99),
    }
    log(summary)
    return summary


def _ms(values: deque, pct: float) -> float | None:
    return round(float(np.percentile(values, pct)) * 1000, 3) if values else None


def _camera(cfg: DeployCfg, meta):  # a DepthReader or a RealSense source
    if cfg.depth_source == "none":
        return None
    if cfg.depth_source == "sim":
        from vmts.deploy.depth_link import DepthReader, block_name

        return DepthReader(block_name(os.environ.get("MROS_DOMAIN_ID", "0")))
    from vmts.deploy.realsense import RealSenseDepth

    return RealSenseDepth(meta.depth)


def run_deploy_cli(cfg: DeployCfg) -> int:
    """``vmts deploy``. Once LimX's SDK has started, leave with ``os._exit`` (its native teardown can crash)."""
    from vmts.deploy.limx import sdk_started

    try:
        deploy(cfg)
    except ConfigError as exc:
        if not sdk_started():
            raise  # the command line prints it as one line, exit 2
        print(f"vmts deploy: error: {exc}", file=sys.stderr, flush=True)
        os._exit(2)
    sys.stdout.flush()
    os._exit(0)
