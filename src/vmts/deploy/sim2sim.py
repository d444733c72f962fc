"""``vmts sim2sim``: an exported policy walks a course in a plain MuJoCo scene, through the deploy runner.

The scene is built from nothing the training env uses but the robot's MJCF: the P1, the course's
boxes and ramps (:mod:`vmts.deploy.courses`), and a camera at the mount ``policy.json`` names,
rendered by MuJoCo's own OpenGL renderer (``--depth renderer``; ``--depth raycast`` casts MuJoCo's
rays instead, for machines without OpenGL). The policy runs from its export folder alone
(:class:`vmts.deploy.runner.PolicyRunner`). A teacher walks too, on the scene's truth as its
privileged inputs (:mod:`vmts.deploy.privileged`): the courses then tell a student's failures from
its teacher's. Two actuator models:

- ``servo``: the training's, MuJoCo position servos (kp, kd from ``policy.json``), implicitfast, 5 ms;
- ``pd_1khz``: what a motor driver does, and LimX's own simulator: explicit PD torques
  tau = clip(kp (q* - q) - kd dq, +-effort) computed every 1 ms on torque motors, Euler integration.

The command is the course's (v_x, v_y) with the heading held at 0 (training's heading controller).
Reported: distance, each obstacle crossed (the base 0.3 m past its end, and still up
:data:`HOLD_S` later or at the end of the run: a robot that tumbles over a step's edge is past it
for a moment), the fall and its cause (the training's terminations:
base or abad contact, tilt > 1 rad, base < 0.25 m over the ground), velocity tracking error and
foot clearance (each swing's highest point over the ground under the foot: on average, before the
obstacles and on flat ground away from them, and every swing's apex with where it was); a JSON and a
video.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from vmts.deploy.courses import SHIPPED, Course, Obstacle, add_course_to_spec, load_course
from vmts.deploy.depth import Intrinsics
from vmts.deploy.metadata import PolicyMetadata
from vmts.deploy.privileged import HeldMap, PrivilegedSpec, contact_friction, privileged_inputs
from vmts.deploy.runner import PolicyRunner, RobotState
from vmts.errors import ConfigError
from vmts.evaluation.video import make_renderer, render_following, write_video
from vmts.outputs import atomic_write, atomic_write_text, check_folder

ACTUATORS = ("servo", "pd_1khz")
DEPTH_SOURCES = ("renderer", "raycast")
TEACHER_MAPS = ("course", "flat")
SPAWN_CLEARANCE_M = 0.02
"""The robot spawns this far above its zero-pose standing height."""
CONTACT_N = 1.0
"""A touch sensor above this force is a contact (the training's termination threshold)."""
PAST_M = 0.3
"""An obstacle is passed when the base is this far beyond its end."""
HOLD_S = 1.0
"""A passed obstacle counts as crossed if the robot has not fallen this long after passing it."""


def held_crossings(passed_s: dict[int, float], fell_at_s: float | None) -> set[int]:
    """The indices of the obstacles crossed.

    Args:
        passed_s: obstacle index -> the time (s) the base passed ``PAST_M`` beyond its end.
        fell_at_s: time of the fall (s), or None when the robot did not fall.

    Returns:
        Those passed at least ``HOLD_S`` before the fall; all of them without a fall.
    """
    if fell_at_s is None:
        return set(passed_s)
    return {i for i, t in passed_s.items() if fell_at_s - t >= HOLD_S}


@dataclass
class Sim2SimCfg:
    """``vmts sim2sim``: walk an exported policy over a course in plain MuJoCo."""

    policy: str
    """Export folder (``policy.onnx`` + ``policy.json``, from ``vmts export``)."""
    course: str = "flat"
    """A shipped course (flat, step_10cm, step_15cm, ramp_20deg, ramp_30deg, stairs), ``all`` of them, or a file."""
    actuator: str = "servo"
    """``servo`` (training's position servos at 5 ms) or ``pd_1khz`` (explicit PD torques at 1 kHz)."""
    depth: str = "renderer"
    """Depth images from MuJoCo's OpenGL ``renderer`` or its ``raycast`` (no OpenGL needed)."""
    output: str = ""
    """Folder of the JSON (and video); empty = ``logs/sim2sim/<policy folder>``."""
    video: bool = True
    """Write an .mp4 of the run (needs OpenGL; skipped with a note without it)."""
    duration_s: float = 0.0
    """Override of the course's duration (0 = the course's)."""
    trials: int = 1
    """Runs per course: trial 0 starts at the nominal pose, the others at a perturbed one (``seed``)."""
    seed: int = 0
    """Seed of the trials' start perturbations (lateral offset +-0.1 m, yaw +-0.1 rad, joints +-0.05 rad)."""
    blank_depth_s: tuple[float, float] = (0.0, 0.0)
    """A window [start, end) (s) in which every depth frame has no return at all (0 everywhere, what a
    covered or failed D435i sends); (0, 0): none. A vision policy must not fall for it."""
    invalid_pixel_prob: float = 0.0
    """Share of each depth frame's pixels sent without a return (0), drawn anew per frame (``seed``,
    trial): what a D435i gives on dark, shiny or sunlit surfaces."""
    shadow: str = ""
    """Export folder of a second policy without a camera (a student's teacher) fed the states the
    policy meets, its last action the policy's (DAgger's labels): each step's mean squared
    difference of the two actions goes into the JSON, the imitation gap along the course. Empty: none."""
    teacher_map_timing: tuple[int, int] = (1, 0)
    """A teacher's map refreshed as a camera's frames: (period, latency), a new map every ``period``
    policy steps, each ``latency`` (0 or 1) periods old, held in between. (1, 0): fresh every step,
    as it trained; (5, 1): the age of a student's depth image."""
    teacher_map: str = "course"
    """A teacher's height map: ``course`` (the ground's heights under its grid) or ``flat`` (level
    ground at the height under the base everywhere: the teacher's map ablated, as a camera covered)."""
    teacher_friction: float = 0.0
    """The friction coefficient a teacher is told (its ``physics_params`` input), the scene's physics
    unchanged; 0: the scene's own (the feet's contact friction). Asks what a teacher does on ground it
    believes more or less slippery than it is: the behaviours a student, which is never told, averages."""


def check_sim2sim_cfg(cfg: Sim2SimCfg) -> list[Course]:
    """The courses of a run, after checking every option (one ``ValueError`` line naming the bad one)."""
    if cfg.actuator not in ACTUATORS:
        raise ConfigError(f"--actuator {cfg.actuator!r}: expected one of {list(ACTUATORS)}")
    if cfg.depth not in DEPTH_SOURCES:
        raise ConfigError(f"--depth {cfg.depth!r}: expected one of {list(DEPTH_SOURCES)}")
    if cfg.duration_s < 0:
        raise ConfigError(f"--duration-s {cfg.duration_s!r} must be >= 0 (0 = the course's)")
    if not 1 <= cfg.trials <= 100:
        raise ConfigError(f"--trials {cfg.trials!r} must be in [1, 100]")
    start, end = cfg.blank_depth_s
    if not (math.isfinite(start) and math.isfinite(end) and 0 <= start <= end):
        raise ConfigError(f"--blank-depth-s {start!r} {end!r}: expected a window 0 <= start <= end (s)")
    if not 0.0 <= cfg.invalid_pixel_prob <= 1.0:
        raise ConfigError(f"--invalid-pixel-prob {cfg.invalid_pixel_prob!r}: expected a probability in [0, 1]")
    period, latency = cfg.teacher_map_timing
    if not (isinstance(period, int) and period >= 1 and latency in (0, 1)):
        raise ConfigError(
            f"--teacher-map-timing {period!r} {latency!r}: expected a period >= 1 (policy steps) and 0 or 1"
        )
    if cfg.teacher_map not in TEACHER_MAPS:
        raise ConfigError(f"--teacher-map {cfg.teacher_map!r}: expected one of {list(TEACHER_MAPS)}")
    if not (math.isfinite(cfg.teacher_friction) and cfg.teacher_friction >= 0):
        raise ConfigError(
            f"--teacher-friction {cfg.teacher_friction!r}: expected a friction coefficient > 0 (0 = the scene's)"
        )
    names = SHIPPED if cfg.course == "all" else (cfg.course,)
    return [load_course(n) for n in names]


@dataclass(frozen=True)
class CameraMount:
    """A depth camera on the base: its pinhole, position (m, base frame) and pitch (rad, positive = down)."""

    intrinsics: Intrinsics
    pos_m: tuple[float, float, float]
    pitch_rad: float
    far_m: float

    @staticmethod
    def of_policy(meta: PolicyMetadata) -> CameraMount | None:
        """The camera ``policy.json`` names (None for a blind policy)."""
        d = meta.depth
        if d is None:
            return None
        return CameraMount(d.intrinsics, d.mount_pos_m, d.mount_pitch_rad, d.far_m)


def build_model(
    course: Course,
    meta: PolicyMetadata,
    actuator: str,
    camera: CameraMount | None = None,
    gantry: bool = False,
    robot: str = "p1",
) -> mujoco.MjModel:
    """The P1, the course, a depth camera (default: the policy's, if any), a light; the actuator model's options.

    ``gantry`` adds an equality weld ``gantry`` of the base to the world (inactive until switched on).
    """
    from vmts.robots.p1 import load_robot_spec

    spec = load_robot_spec(robot)
    if actuator == "pd_1khz":
        spec.option.timestep = 0.001
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    else:  # training's servos, with the policy's gains: force = kp (q* - q) - kd dq
        spec.option.timestep = meta.raw.get("sim_dt_s", 0.005)
        kp, kd = getattr(meta, "kp", None), getattr(meta, "kd", None)
        if kp is not None and kd is not None:
            for act in spec.actuators:
                act.gainprm[0], act.biasprm[1], act.biasprm[2] = kp, -kp, -kd
    add_course_to_spec(spec, course)
    camera = camera or CameraMount.of_policy(meta)
    if camera is not None:
        k = camera.intrinsics
        cam = spec.body("base").add_camera()
        cam.name = "depth_camera"
        cam.pos = list(camera.pos_m)
        s, c = math.sin(camera.pitch_rad), math.cos(camera.pitch_rad)
        # MuJoCo cameras look along -z with x right, y up: right = -y_base, up = the pitched z
        cam.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
        cam.alt.xyaxes = [0.0, -1.0, 0.0, s, 0.0, c]
        cam.fovy = math.degrees(2 * math.atan(k.height / (2 * k.fy)))
    if gantry:
        eq = spec.add_equality()
        eq.name, eq.type, eq.objtype = "gantry", mujoco.mjtEq.mjEQ_WELD, mujoco.mjtObj.mjOBJ_BODY
        eq.name1, eq.active = "base", False
    light = spec.worldbody.add_light()
    light.pos, light.dir, light.castshadow = [0.0, 0.0, 5.0], [0.0, 0.2, -1.0], False
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 640, 360
    model = spec.compile()
    if actuator == "pd_1khz":  # torque motors: ctrl is the joint torque (N m), clipped at the effort limit
        model.actuator_gaintype[:] = mujoco.mjtGain.mjGAIN_FIXED
        model.actuator_biastype[:] = mujoco.mjtBias.mjBIAS_NONE
        model.actuator_gainprm[:] = 0.0
        model.actuator_gainprm[:, 0] = 1.0
        model.actuator_biasprm[:] = 0.0
        model.actuator_ctrllimited[:] = 1
        model.actuator_ctrlrange[:] = [-meta.effort_limit_n_m, meta.effort_limit_n_m]
    return model


class DepthSource:
    """z-depth (m, 0 = no return) at the scene's depth camera: MuJoCo's renderer or its ray casting."""

    def __init__(self, model: mujoco.MjModel, camera: CameraMount, kind: str) -> None:
        self.model, self.spec, self.kind, self.far_m = model, camera.intrinsics, kind, camera.far_m
        self.cam = model.camera("depth_camera").id
        self.renderer = None
        if kind == "renderer":
            try:
                self.renderer = mujoco.Renderer(model, height=self.spec.height, width=self.spec.width)
            except Exception as exc:  # no GL platform on this machine
                why = f"{type(exc).__name__}: {exc}"
                raise ConfigError(f"--depth renderer needs OpenGL ({why}); use --depth raycast") from exc
            self.renderer.enable_depth_rendering()
        d = self.spec
        v, u = np.meshgrid(np.arange(d.height), np.arange(d.width), indexing="ij")
        # camera frame (x optical, y left, z up): pixel (u, v) looks along (1, -(u - cx) / fx, -(v - cy) / fy)
        self.rays_c = np.stack([np.ones_like(u, float), -(u - d.cx) / d.fx, -(v - d.cy) / d.fy], -1).reshape(-1, 3)

    def close(self) -> None:
        """Free the renderer's OpenGL context."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def frame(self, data: mujoco.MjData) -> np.ndarray:
        """[H, W] z-depth (m) now; no return (beyond the far clip or nothing hit) = 0."""
        far = self.far_m
        if self.renderer is not None:
            self.renderer.update_scene(data, camera=self.cam)
            return self.renderer.render().astype(np.float32)  # nothing in view: the far plane, read as far
        # MuJoCo camera frame: x right, y up, -z optical -> ours: x optical = -z, y left = -x, z up = y
        xmat = data.cam_xmat[self.cam].reshape(3, 3)
        to_world = np.stack([-xmat[:, 2], -xmat[:, 0], xmat[:, 1]], axis=1)
        dirs = self.rays_c / np.linalg.norm(self.rays_c, axis=1, keepdims=True)
        world = dirs @ to_world.T
        n = len(world)
        dist = np.zeros(n)
        geomid = np.zeros(n, dtype=np.int32)
        mujoco.mj_multiRay(
            self.model, data, data.cam_xpos[self.cam], world.reshape(-1), None, 1, -1, geomid, dist, None, n, far * 3
        )
        z = np.where(geomid >= 0, dist * dirs[:, 0], 0.0)
        return z.reshape(self.spec.height, self.spec.width).astype(np.float32)


def _sensor(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    s = model.sensor(name)
    return data.sensordata[s.adr[0] : s.adr[0] + s.dim[0]]


def write_depth_strip(path: Path, base_x_m: list[float], columns_m: list[np.ndarray]) -> str:
    """Save the centre column of each depth frame sent to the policy with the base's x then; the file's name.

    ``base_x_m``: [F] (m); ``columns_m``: F arrays [H] of z-depth (m, top row first, 0 = no return),
    stored as float16 (mm resolution up to 2 m) in a compressed ``.npz``, written atomically.
    """
    x, cols = np.asarray(base_x_m, np.float32), np.stack(columns_m).astype(np.float16)
    atomic_write(path, lambda tmp: np.savez_compressed(tmp, base_x_m=x, column_m=cols))
    return path.name


def run_course(
    cfg: Sim2SimCfg, course: Course, runner: PolicyRunner, out: Path, trial: int = 0, shadow: PolicyRunner | None = None
) -> dict:
    """Walk one course once; the summary dict (also written as ``<course>_<actuator>[_t<trial>].json``).

    ``shadow`` (``cfg.shadow``'s runner) acts on the same states beside the policy without moving the robot.
    """
    from vmts.robots.p1 import FOOT_NAMES, P1

    meta = runner.meta
    model = build_model(course, meta, cfg.actuator)
    data = mujoco.MjData(model)
    joint_adr = [model.joint(j).qposadr[0] for j in meta.joint_names]
    dof_adr = [model.joint(j).dofadr[0] for j in meta.joint_names]
    data.qpos[2] = course.ground_height(0.0) + P1.zero_pose_base_height_m + SPAWN_CLEARANCE_M
    data.qpos[joint_adr] = meta.default_joint_pos_rad
    if trial > 0:  # a perturbed start: beside the line, turned a little, joints off their default
        rng = np.random.default_rng([cfg.seed, trial])
        yaw = rng.uniform(-0.1, 0.1)
        data.qpos[1] = rng.uniform(-0.1, 0.1)
        data.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        data.qpos[joint_adr] += rng.uniform(-0.05, 0.05, len(joint_adr))
    mujoco.mj_forward(model, data)
    mount = CameraMount.of_policy(meta)
    depth = DepthSource(model, mount, cfg.depth) if mount is not None else None
    video_renderer = make_renderer(model, 640, 360) if cfg.video else None  # None without OpenGL: JSON only
    frames: list[np.ndarray] = []
    substeps = round(meta.control_dt_s / model.opt.timestep)
    duration = cfg.duration_s or course.duration_s
    steps = round(duration / meta.control_dt_s)
    yaw_range = meta.command_ranges["ang_vel_yaw"]
    stiffness = float(meta.raw["commands"].get("heading_stiffness", 0.5))
    kp, kd, effort = meta.kp, meta.kd, meta.effort_limit_n_m
    teacher = PrivilegedSpec.of_policy(meta) if meta.privileged_terms else None
    shadow_teacher = PrivilegedSpec.of_policy(shadow.meta) if shadow and shadow.meta.privileged_terms else None
    friction = cfg.teacher_friction or contact_friction(model)
    held_map, shadow_map = HeldMap(*cfg.teacher_map_timing), HeldMap(*cfg.teacher_map_timing)
    foot_force = np.zeros(2)  # the feet's highest normal force over the last policy step (N)
    force_adr = [model.sensor(f"{foot}_force").adr[0] for foot in FOOT_NAMES]
    feels_feet = teacher is not None or shadow_teacher is not None

    def teacher_inputs(spec: PrivilegedSpec | None, held: HeldMap, k: int) -> dict[str, np.ndarray] | None:
        """A teacher's privileged inputs now, its map aged by ``held`` (None for a policy without any)."""
        if spec is None:
            return None
        got = privileged_inputs(spec, course, data, foot_force, friction, cfg.teacher_map == "flat")
        got["height_map"] = held.update(k, got["height_map"])
        return got

    runner.reset()
    if shadow is not None:
        shadow.reset()
    gaps: list[tuple[float, float]] = []  # (base x (m), the two policies' mean squared action difference)
    errors, clear_now, apex_x, apexes = [], np.zeros(2), np.zeros(2), []
    blank_from, blank_to = cfg.blank_depth_s
    blank_frames = 0
    pixel_rng = np.random.default_rng([cfg.seed, trial, 1])
    strip_x: list[float] = []
    strip: list[np.ndarray] = []
    passed: dict[int, float] = {}
    fall = None
    t = 0.0
    for k in range(steps):
        quat = data.qpos[3:7].copy()  # the state just reached (MuJoCo's sensors lag one physics step behind it)
        yaw = math.atan2(2 * (quat[0] * quat[3] + quat[1] * quat[2]), 1 - 2 * (quat[2] ** 2 + quat[3] ** 2))
        yaw_rate = float(np.clip(stiffness * math.remainder(0.0 - yaw, 2 * math.pi), *yaw_range))
        command = np.array([*course.command, yaw_rate])
        state = RobotState(
            data.qpos[joint_adr].copy(),
            data.qvel[dof_adr].copy(),
            quat,
            data.qvel[3:6].copy(),
            command,
        )
        frame = None
        if depth is not None and runner.needs_depth:
            if blank_from <= t < blank_to:  # the camera returns nothing: no pixel has a depth (none rendered)
                pinhole = depth.spec
                frame = np.zeros((pinhole.height, pinhole.width), dtype=np.float32)
                blank_frames += 1
            else:
                mujoco.mj_forward(model, data)  # the camera's pose of the state just reached
                frame = depth.frame(data)
                if cfg.invalid_pixel_prob > 0:
                    frame[pixel_rng.random(frame.shape) < cfg.invalid_pixel_prob] = 0.0
            strip_x.append(round(float(data.qpos[0]), 3))
            strip.append(frame[:, frame.shape[1] // 2].copy())
        target = runner.step(state, frame, teacher_inputs(teacher, held_map, k))
        if shadow is not None:
            label = shadow.step(state, None, teacher_inputs(shadow_teacher, shadow_map, k))
            shadow.last_action = runner.last_action.copy()  # its o_t next step: the action the robot got
            gaps.append((float(data.qpos[0]), float(np.mean(((target - label) / meta.action_scale) ** 2))))
        foot_force[:] = 0.0
        for _ in range(substeps):
            if cfg.actuator == "pd_1khz":
                q, dq = data.qpos[joint_adr], data.qvel[dof_adr]
                data.ctrl[:] = np.clip(kp * (target - q) - kd * dq, -effort, effort)
            else:
                data.ctrl[:] = target
            mujoco.mj_step(model, data)
            if feels_feet:
                np.maximum(foot_force, data.sensordata[force_adr], out=foot_force)
        t = (k + 1) * meta.control_dt_s
        # tracking: base velocity in the yaw frame against the command
        c, s = math.cos(yaw), math.sin(yaw)
        v = data.qvel[:2]
        v_yaw = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])
        errors.append(float(np.linalg.norm(v_yaw - np.asarray(course.command))))
        # foot clearance: each swing's highest point over the ground under the foot
        for i, foot in enumerate(FOOT_NAMES):
            pos = _sensor(model, data, f"{foot}_pos")
            h = float(pos[2] - course.ground_height(pos[0])) - 0.032  # the sphere's bottom
            if _sensor(model, data, f"{foot}_force")[0] > CONTACT_N:
                if clear_now[i] > 0.01:
                    apexes.append((float(apex_x[i]), float(clear_now[i])))
                clear_now[i] = 0.0
            elif h > clear_now[i]:
                clear_now[i], apex_x[i] = h, float(pos[0])
        x = float(data.qpos[0])
        for ob in course.obstacles:
            if ob.index not in passed and x > ob.end_m + PAST_M:
                passed[ob.index] = t
        fall = _fall_cause(model, data, course)
        if video_renderer is not None and k % 2 == 0:
            frames.append(render_following(video_renderer, data, 2.5, 90.0, -12.0, 0.2))
        if fall:
            break
    if depth is not None:
        depth.close()
    if video_renderer is not None:
        video_renderer.close()
    crossed = held_crossings(passed, t if fall else None)
    obstacles = course.obstacles
    summary = {
        "course": course.name,
        "trial": trial,
        "policy": str(meta.path.parent),
        "method": meta.method,
        "actuator": cfg.actuator,
        "depth": cfg.depth if meta.depth is not None else "none",
        "command_m_s": list(course.command),
        "duration_s": duration,
        "time_s": round(t, 3),
        "distance_m": round(float(data.qpos[0]), 3),
        "fell": fall is not None,
        "fall_cause": fall,
        "obstacles": [
            {
                "label": ob.label,
                "start_m": ob.start_m,
                "end_m": ob.end_m,
                "crossed": ob.index in crossed,
                "time_s": passed.get(ob.index),
            }
            for ob in course.obstacles
        ],
        "crossed": sum(ob.index in crossed for ob in course.obstacles),
        "lin_vel_error_m_s": round(float(np.mean(errors)), 4) if errors else None,
        "foot_clearance_m": round(float(np.mean([a for _, a in apexes])), 4) if apexes else None,
        "swings": len(apexes),
        **swing_clearance(apexes, course.obstacles),
        "blank_depth_s": list(cfg.blank_depth_s),
        "blank_depth_frames": blank_frames,
        "invalid_pixel_prob": cfg.invalid_pixel_prob,
        "teacher_map": cfg.teacher_map if teacher is not None else None,
        "teacher_map_timing": list(cfg.teacher_map_timing) if teacher is not None else None,
        "teacher_friction": friction if teacher is not None or shadow_teacher is not None else None,
        "swing_apexes": [[round(x, 3), round(a, 4)] for x, a in apexes],
        "shadow": None if shadow is None else {"policy": str(shadow.meta.path.parent), **gap_split(gaps, obstacles)},
        "shadow_gap": [[round(x, 3), round(g, 5)] for x, g in gaps],
        "depth_strip": None,
    }
    stem = f"{course.name}_{cfg.actuator}" + (f"_t{trial}" if cfg.trials > 1 else "")
    if strip:  # beside the JSON: [frames] base x (m) and [frames, rows] centre columns (m, top row first, 0 = none)
        summary["depth_strip"] = write_depth_strip(out / f"{stem}_depth_strip.npz", strip_x, strip)
    atomic_write_text(out / f"{stem}.json", json.dumps(summary, indent=2) + "\n")
    if frames:
        summary["video"] = str(write_video(out / f"{stem}.mp4", frames, fps=round(0.5 / meta.control_dt_s)))
    return summary


APPROACH_M = 0.6
"""A swing is "before an obstacle" when its apex lies within this distance before the obstacle's start."""
AWAY_M = 1.0
"""A swing is "away" (flat ground) when its apex lies this far or farther from every obstacle."""


def split_by_obstacles(
    points: list[tuple[float, float]], obstacles: Sequence[Obstacle]
) -> tuple[list[float], list[float]]:
    """The values of (x (m), value) pairs whose x lies before an obstacle, and those away from all.

    Before: x in [start - ``APPROACH_M``, start) of an obstacle; away: at least ``AWAY_M`` from
    every obstacle's extent (flat ground).
    """
    before = [v for x, v in points if any(ob.start_m - APPROACH_M <= x < ob.start_m for ob in obstacles)]
    away = [v for x, v in points if all(x < ob.start_m - AWAY_M or x > ob.end_m + AWAY_M for ob in obstacles)]
    return before, away


def _mean(v: list[float], digits: int = 4) -> float | None:
    return round(float(np.mean(v)), digits) if v else None


def swing_clearance(apexes: list[tuple[float, float]], obstacles: Sequence[Obstacle]) -> dict:
    """Mean swing apex (m) before the obstacles and away from them, from (apex x, apex height) pairs.

    The paper's figure of a student that raises its feet when it sees an obstacle: a swing whose
    apex lies before an obstacle against one on flat ground (:func:`split_by_obstacles`). Either
    is None without such swings.
    """
    before, away = split_by_obstacles(apexes, obstacles)
    return {
        "foot_clearance_before_obstacles_m": _mean(before),
        "swings_before_obstacles": len(before),
        "foot_clearance_away_m": _mean(away),
        "swings_away": len(away),
    }


def gap_split(gaps: list[tuple[float, float]], obstacles: Sequence[Obstacle]) -> dict:
    """The mean imitation gap over the whole run, before the obstacles and away from them.

    ``gaps``: (base x (m), mean squared action difference) per policy step; a part without steps is None.
    """
    before, away = split_by_obstacles(gaps, obstacles)
    return {
        "gap": _mean([g for _, g in gaps], 5),
        "gap_before_obstacles": _mean(before, 5),
        "gap_away": _mean(away, 5),
    }


def _fall_cause(model: mujoco.MjModel, data: mujoco.MjData, course: Course) -> str | None:
    """The training's termination causes of the current state, or None."""
    from vmts.robots.p1 import TERMINATION_CONTACT_SENSORS

    for name in TERMINATION_CONTACT_SENSORS:
        if _sensor(model, data, name)[0] > CONTACT_N:
            return "base_contact" if name == "base_contact" else "abad_contact"
    w, x, y, _ = _sensor(model, data, "base_quat")
    up_z = 1 - 2 * (x * x + y * y)  # the base's z axis, world z component
    if math.acos(float(np.clip(up_z, -1.0, 1.0))) > 1.0:
        return "tilt"
    if data.qpos[2] - course.ground_height(data.qpos[0]) < 0.25:
        return "low_base"
    return None


def output_folder(cfg: Sim2SimCfg) -> Path:
    """Where a run's files go: ``--output``, or ``logs/sim2sim/<policy folder>``."""
    return Path(cfg.output) if cfg.output else Path("logs") / "sim2sim" / Path(cfg.policy).resolve().name


def sim2sim(cfg: Sim2SimCfg) -> list[dict]:
    """Walk the configured course(s); one summary per run.

    Each run's JSON (and video) goes to the output folder, and the list of them to ``summary_<actuator>.json``.
    """
    courses = check_sim2sim_cfg(cfg)
    runner = PolicyRunner(cfg.policy, simulated=True)  # a teacher walks on the scene's truth
    if cfg.blank_depth_s[1] > cfg.blank_depth_s[0] and runner.meta.depth is None:
        raise ConfigError(f"--blank-depth-s: the policy in {cfg.policy!r} sees no depth; there is nothing to blank")
    if cfg.invalid_pixel_prob > 0 and runner.meta.depth is None:
        raise ConfigError(f"--invalid-pixel-prob: the policy in {cfg.policy!r} sees no depth; it has no pixels")
    shadow = PolicyRunner(cfg.shadow, simulated=True) if cfg.shadow else None
    if shadow is not None and shadow.meta.depth is not None:
        raise ConfigError(f"--shadow {cfg.shadow!r} reads a camera; a shadow must see without one (a teacher, Blind)")
    maps = [r for r in (runner, shadow) if r is not None and "height_map" in dict(r.meta.privileged_terms)]
    if (cfg.teacher_map != "course" or cfg.teacher_map_timing != (1, 0)) and not maps:
        raise ConfigError(
            f"--teacher-map {cfg.teacher_map!r} --teacher-map-timing {list(cfg.teacher_map_timing)}: "
            f"neither the policy in {cfg.policy!r} nor a shadow reads a height map"
        )
    if cfg.teacher_friction and not any(r is not None and r.meta.privileged_terms for r in (runner, shadow)):
        raise ConfigError(
            f"--teacher-friction {cfg.teacher_friction!r}: neither the policy in {cfg.policy!r} nor a shadow "
            "is a teacher (none is told the friction)"
        )
    out = output_folder(cfg)
    check_folder(out, "--output")
    out.mkdir(parents=True, exist_ok=True)
    results = [run_course(cfg, c, runner, out, t, shadow) for c in courses for t in range(cfg.trials)]
    atomic_write_text(out / f"summary_{cfg.actuator}.json", json.dumps(results, indent=2) + "\n")
    return results


def summary_line(r: dict) -> str:
    """One line of a course's outcome."""
    crossed = f"{r['crossed']}/{len(r['obstacles'])} obstacles" if r["obstacles"] else "no obstacles"
    fell = f"fell at {r['time_s']:.1f} s ({r['fall_cause']})" if r["fell"] else f"walked {r['time_s']:.0f} s"
    err = r["lin_vel_error_m_s"]
    clear = r["foot_clearance_m"]
    gap = f", gap to the shadow {r['shadow']['gap']:.4f}" if r.get("shadow") else ""
    return (
        f"{r['course']:<11} {r['actuator']:<8} t{r['trial']} {r['distance_m']:6.2f} m, {crossed}, {fell}, "
        f"vel. error {err:.3f} m/s, clearance {clear * 100 if clear else 0:.1f} cm{gap}"
    )


def run_sim2sim_cli(cfg: Sim2SimCfg) -> int:
    """``vmts sim2sim``: print a line per course and where the files went."""
    for r in sim2sim(cfg):
        print(summary_line(r))
    print(f"wrote {output_folder(cfg)}/")
    return 0
