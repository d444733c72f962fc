"""``vmts sim-robot``: a MuJoCo P1 behind LimX's SDK (its simulator side), so ``vmts deploy`` runs end to end here.

The robot stands on a course (:mod:`vmts.deploy.courses`) at its default pose, held by a gantry (a
weld of the base to the world) until ``gantry_s`` after the first joint command. Physics steps at
1 kHz with the drive law of the SDK's command, tau = Kp (q* - q) + Kd (dq* - dq) + tau_ff clipped
at the effort limit (what LimX's own simulator does); joint state and IMU go out at 500 Hz, paced
to the wall clock. A depth camera at the mount of ``--policy``'s ``policy.json`` renders frames of a
D435i-like pinhole (``--camera-size``, 87 deg across) at ``--camera-hz`` into shared memory
(:mod:`vmts.deploy.depth_link`), which ``vmts deploy --depth-source sim`` reads and resamples as it
would a real D435i's. At the end a JSON records the distance walked, the fall, and the real-time factor.
"""

from __future__ import annotations

import json
import math
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import mujoco
import numpy as np

from vmts.deploy.courses import load_course
from vmts.deploy.depth import Intrinsics
from vmts.deploy.depth_link import DepthWriter, block_name
from vmts.deploy.metadata import PolicyMetadata, read_policy_metadata
from vmts.deploy.sim2sim import DEPTH_SOURCES, CameraMount, DepthSource, _fall_cause, build_model
from vmts.errors import ConfigError
from vmts.outputs import atomic_write_text, check_folder

D435I_HFOV_DEG = 87.0


@dataclass
class SimRobotCfg:
    """``vmts sim-robot``: a simulated P1 on LimX's SDK (start it before ``vmts deploy --robot-ip 127.0.0.1``)."""

    course: str = "flat"
    """A shipped course or a course file."""
    policy: str = ""
    """Export folder whose ``policy.json`` places the depth camera (empty: no camera, for a blind policy)."""
    camera_size: tuple[int, int] = (212, 120)
    """Width, height (pixels) of the simulated D435i (87 deg across; a real one streams 848 x 480)."""
    camera_hz: float = 30.0
    """Frames per second of the camera."""
    depth: str = "renderer"
    """MuJoCo's OpenGL ``renderer`` or ``raycast`` (no OpenGL)."""
    gantry_s: float = 1.0
    """The gantry lets go this long after the first joint command (the controller's stand phase: 1 s)."""
    duration_s: float = 0.0
    """Stop after this much simulated time (0 = until Ctrl-C)."""
    output: str = ""
    """JSON of the run (empty: ``logs/sim_robot/<course>.json``)."""


def check_sim_robot_cfg(cfg: SimRobotCfg) -> None:
    """Raise ``ValueError`` naming a bad option."""
    if cfg.depth not in DEPTH_SOURCES:
        raise ConfigError(f"--depth {cfg.depth!r}: expected one of {list(DEPTH_SOURCES)}")
    w, h = cfg.camera_size
    if not (16 <= w <= 1280 and 16 <= h <= 720):
        raise ConfigError(f"--camera-size {w} {h}: expected 16-1280 x 16-720 pixels")
    if not 0 < cfg.camera_hz <= 500:  # also refuses NaN
        raise ConfigError(f"--camera-hz {cfg.camera_hz!r} must be in (0, 500] (the physics runs at 1 kHz)")
    for name in ("gantry_s", "duration_s"):
        if not getattr(cfg, name) >= 0:
            raise ConfigError(f"--{name.replace('_', '-')} {getattr(cfg, name)!r} must be >= 0")


def sensor_camera(cfg: SimRobotCfg, mount: CameraMount) -> CameraMount:
    """The simulated D435i at the policy's mount: ``camera_size`` pixels across 87 deg, square pixels."""
    w, h = cfg.camera_size
    f = 0.5 * w / math.tan(math.radians(D435I_HFOV_DEG) / 2)
    return CameraMount(Intrinsics(w, h, f, f, (w - 1) / 2, (h - 1) / 2), mount.pos_m, mount.pitch_rad, mount.far_m)


def run_sim_robot(cfg: SimRobotCfg) -> dict:
    """Serve the simulated P1 until the duration or a stop signal; the run's summary."""
    from vmts.deploy.limx import LimxSimSide
    from vmts.robots.p1 import JOINT_NAMES, P1

    check_sim_robot_cfg(cfg)
    course = load_course(cfg.course)
    out = Path(cfg.output) if cfg.output else Path("logs") / "sim_robot" / f"{course.name}.json"
    check_folder(out.parent, "--output")
    meta = read_policy_metadata(cfg.policy) if cfg.policy else None
    mount = CameraMount.of_policy(meta) if meta is not None else None
    camera = sensor_camera(cfg, mount) if mount is not None else None
    model = build_model(course, meta or cast(PolicyMetadata, _BlindMeta()), "pd_1khz", camera=camera, gantry=True)
    data = mujoco.MjData(model)
    jq = [model.joint(j).qposadr[0] for j in JOINT_NAMES]
    jv = [model.joint(j).dofadr[0] for j in JOINT_NAMES]
    data.qpos[2] = course.ground_height(0.0) + P1.zero_pose_base_height_m + 0.005
    mujoco.mj_forward(model, data)
    weld = hold_base(model, data)
    depth = DepthSource(model, camera, cfg.depth) if camera is not None else None
    stop = {"signal": None}

    def on_signal(sig: int, _frame: object) -> None:
        stop["signal"] = sig

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, on_signal)
    effort = P1.effort_limit_nm
    dt = model.opt.timestep
    camera_period = round(1.0 / (cfg.camera_hz * dt))
    first_cmd_t, released_at, fall, published, sim_t = None, None, None, 0, 0.0
    wall0 = time.monotonic()
    step = 0
    seen = "off" if camera is None else f"{cfg.camera_size[0]} x {cfg.camera_size[1]}"
    writer = None
    try:
        writer = DepthWriter(block_name(os.environ.get("MROS_DOMAIN_ID", "0")), camera.intrinsics) if camera else None
        side = LimxSimSide(JOINT_NAMES)
        print(f"sim-robot: {course.name}, camera {seen}, waiting for commands", flush=True)
        while stop["signal"] is None and (cfg.duration_s <= 0 or sim_t < cfg.duration_s):
            cmd, _ = side.latest_command()
            q, dq = data.qpos[jq], data.qvel[jv]
            if cmd is not None:
                cq, cdq, tau, kp, kd = cmd
                data.ctrl[:] = np.clip(kp * (cq - q) + kd * (cdq - dq) + tau, -effort, effort)
                if first_cmd_t is None:
                    first_cmd_t = sim_t
            else:
                data.ctrl[:] = 0.0
            if first_cmd_t is not None and released_at is None and sim_t - first_cmd_t >= cfg.gantry_s:
                data.eq_active[weld], released_at = 0, sim_t
            mujoco.mj_step(model, data)
            step += 1
            sim_t = step * dt
            if step % 2 == 0:  # the IMU of the state just reached (MuJoCo's sensors lag one step behind it)
                quat, gyro = data.qpos[3:7], data.qvel[3:6]
                side.publish(data.qpos[jq], data.qvel[jv], data.actuator_force, quat, gyro, _specific_force(data, quat))
                published += 1
                lag = sim_t - (time.monotonic() - wall0)
                if lag > 0:
                    time.sleep(lag)
            if writer is not None and depth is not None and step % camera_period == 0:
                mujoco.mj_forward(model, data)  # the camera's pose of the state just reached
                writer.publish(depth.frame(data))
            if released_at is not None and fall is None:
                fall = _fall_cause(model, data, course)
                if fall:
                    print(f"sim-robot: fell at {sim_t:.2f} s ({fall})", flush=True)
    finally:
        if writer is not None:
            writer.close()
        if depth is not None:
            depth.close()
    wall = time.monotonic() - wall0
    summary = {
        "course": course.name,
        "sim_time_s": round(sim_t, 3),
        "wall_time_s": round(wall, 3),
        "realtime_factor": round(sim_t / wall, 3) if wall > 0 else None,
        "first_command_s": first_cmd_t,
        "gantry_released_s": released_at,
        "distance_m": round(float(data.qpos[0]), 3),
        "fell": fall is not None,
        "fall_cause": fall,
        "states_published": published,
        "camera": None if camera is None else list(cfg.camera_size),
    }
    atomic_write_text(out, json.dumps(summary, indent=2) + "\n")
    rtf = summary["realtime_factor"]
    print(f"sim-robot: {summary['distance_m']} m in {sim_t:.1f} s (real-time factor {rtf}); wrote {out}")
    return summary


def _specific_force(data: mujoco.MjData, quat_wxyz: np.ndarray) -> np.ndarray:
    """[3] what an accelerometer on the base reads: R^T (a - g), base frame (m/s^2)."""
    conj = np.array([quat_wxyz[0], -quat_wxyz[1], -quat_wxyz[2], -quat_wxyz[3]])
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, data.qacc[:3] - np.array([0.0, 0.0, -9.81]), conj)
    return out


def hold_base(model: mujoco.MjModel, data: mujoco.MjData) -> int:
    """Switch on the gantry: weld the base to the world at its current pose (upright); its id."""
    weld = model.eq("gantry").id
    model.eq_data[weld, 0:3] = 0.0  # anchor at the world origin
    model.eq_data[weld, 3:6] = -data.qpos[:3]  # the world's origin seen from the upright base
    model.eq_data[weld, 6:10] = [1.0, 0.0, 0.0, 0.0]
    model.eq_data[weld, 10] = 1.0
    data.eq_active[weld] = 1
    return weld


class _BlindMeta:
    """The policy.json fields the scene reads when no policy is given (the P1's own values)."""

    def __init__(self) -> None:
        from vmts.robots.p1 import P1

        self.depth = None
        self.effort_limit_n_m = P1.effort_limit_nm
        self.raw: dict = {}


def run_sim_robot_cli(cfg: SimRobotCfg) -> int:
    """``vmts sim-robot``. Once LimX's SDK has started, leave with ``os._exit`` (its native teardown can crash)."""
    import sys

    from vmts.deploy.limx import sdk_started

    try:
        run_sim_robot(cfg)
    except ConfigError as exc:
        if not sdk_started():
            raise
        print(f"vmts sim-robot: error: {exc}", file=sys.stderr, flush=True)
        os._exit(2)
    sys.stdout.flush()
    os._exit(0)
