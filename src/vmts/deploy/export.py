"""``vmts export``: a checkpoint as ONNX plus a JSON of everything a robot needs to run it.

Any method exports: feed-forward actors (Blind, the teachers) take the concatenation of their
observation groups as one input ``obs`` [1, D]; the depth students take ``obs`` [1, 29],
``proprio_history`` [1, L, 29], ``depth`` [1, 1, H, W] and their GRU state ``h_in`` [1, 1, Hd] and
return ``actions`` and ``h_out`` (feed ``h_out`` back; zeros at start); PIE takes ``obs``,
``proprio_history`` and its 2 depth frames ``depth`` [1, 2, H, W]. The observation normalizer
is inside the graph, so the inputs are the env's scaled observations. ``policy.json`` (its schema
and reader: ``vmts.deploy.metadata``) holds everything else a robot needs, each with its unit, frame
and formula: joint order, limits, default pose, action scale and clip, gains and actuator model,
control period, the observation terms with their sources and scales, the gait clock, the command
ranges, the history and GRU state, and the depth camera (mount, axes, intrinsics, invalid pixels,
refresh timing, latency, normalization).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, cast

import torch

from vmts.outputs import atomic_write_text, check_folder

ONNX_OPSET = 18


@dataclass
class ExportCfg:
    """``vmts export``: write a checkpoint's policy as ONNX and its deployment metadata."""

    checkpoint: str
    """Checkpoint (model_*.pt) of any method."""
    output: str = ""
    """Folder for ``policy.onnx`` and ``policy.json``; empty = ``<checkpoint folder>/export_<iteration>``."""


def export_policy(cfg: ExportCfg) -> dict[str, Path]:
    """Export; returns the written files by kind (``onnx``, ``json``).

    Raises:
        ConfigError: a bad checkpoint or output folder (named).
    """
    from vmts.envs.locomotion import LocomotionEnv
    from vmts.evaluation.policy import load_policy, load_train_cfg

    train_cfg, data = load_train_cfg(cfg.checkpoint)
    out = Path(cfg.output) if cfg.output else Path(cfg.checkpoint).parent / f"export_{int(data['iter'])}"
    check_folder(out, "--output")
    env_cfg = copy.deepcopy(train_cfg.env)
    env_cfg.num_envs, env_cfg.nthread = 1, 1
    env = LocomotionEnv(env_cfg, device="cpu")
    try:
        actor = cast(Any, load_policy(data, train_cfg, env)).actor  # the rsl_rl model, with its as_onnx
        module = actor.as_onnx(verbose=False).eval()
        meta = deployment_metadata(env, train_cfg, module, data)
    finally:
        env.close()
    out.mkdir(parents=True, exist_ok=True)
    onnx_path = out / "policy.onnx"
    write_onnx(module, onnx_path)
    json_path = atomic_write_text(out / "policy.json", json.dumps(meta, indent=2) + "\n")
    return {"onnx": onnx_path, "json": json_path}


def write_onnx(module: Any, path: Path) -> None:
    """Export ``module`` (with ``get_dummy_inputs``, ``input_names``, ``output_names``) to one ONNX file."""
    tmp = path.with_name(f".{path.stem}.tmp.onnx")
    try:
        torch.onnx.export(
            module,
            module.get_dummy_inputs(),
            str(tmp),
            input_names=module.input_names,
            output_names=module.output_names,
            opset_version=ONNX_OPSET,
            external_data=False,  # one file: the weights are small
            verbose=False,
        )
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def deployment_metadata(env, train_cfg, module: Any, data: dict) -> dict:
    """Everything besides the graph that a robot needs to run the policy (schema: ``vmts.deploy.metadata``).

    Every quantity names its unit, frame, order and formula, so a deployer never reads the source.
    ``module`` is the model's ONNX wrapper (its ``as_onnx``: ``input_names``, ``output_names``,
    ``get_dummy_inputs``).
    """
    from vmts.deploy.metadata import SCHEMA_VERSION
    from vmts.envs.observations import group_layout
    from vmts.robots.p1 import P1
    from vmts.training.methods import get_method

    method = get_method(train_cfg.method)
    c = env.cfg
    r = c.randomization
    explicit = float(r.explicit_pd_prob) if r.enabled else 0.0
    inputs = []
    for name, tensor in zip(module.input_names, module.get_dummy_inputs(), strict=True):
        entry: dict = {"name": name, "shape": list(tensor.shape)}
        if name == "obs":
            groups = ["policy"] if method.depth_frames else list(method.actor_groups)
            entry["layout"] = [
                {"group": g, "term": t, "size": k} for g in groups for t, k in group_layout(env, env.obs_groups[g])
            ]
        inputs.append(entry)
    model = env.sim.model_of(0)
    limits = [[float(lo), float(hi)] for lo, hi in (model.joint(j).range for j in P1.joint_names)]
    meta = {
        "schema_version": SCHEMA_VERSION,
        "method": train_cfg.method,
        "iteration": int(data["iter"]),
        "onnx_opset": ONNX_OPSET,
        "inputs": inputs,
        "outputs": [{"name": n} for n in module.output_names],
        "robot": {
            "name": c.robot,
            "joint_names": list(P1.joint_names),
            "joint_order": "every per-joint list (observations, actions, gains, limits) is in joint_names order",
            "default_joint_pos_rad": list(P1.default_joint_pos_rad),
            "joint_limits_rad": limits,
            "action_scale": P1.action_scale,
            "action_clip": 100.0,
            "joint_target": "q_target = default_joint_pos_rad + action_scale * clip(action, -action_clip, action_clip)",
            "kp_n_m_per_rad": P1.kp_n_per_rad,
            "kd_n_m_s_per_rad": P1.kd_n_s_per_rad,
            "effort_limit_n_m": P1.effort_limit_nm,
            "velocity_limit_rad_s": P1.velocity_limit_rad_s,
            "actuator": (
                f"trained with MuJoCo position servos: tau = clip(kp (q_target - q) - kd dq, +-effort_limit), "
                f"evaluated at every {c.sim_dt_s} s physics step, the target held for {c.decimation} of them; "
                f"{explicit:.0%} of the robots had the law evaluated explicitly (Euler: the torque of each step "
                "from its start state, as a motor driver computes it), the others implicitly (implicitfast); "
                "kp and kd were randomized by the training's factors, and actions were delayed by up to "
                f"{r.step_delay_s[1] * 1000:.0f} ms"
            ),
            "actuator_training": {
                "explicit_pd_share": explicit,
                "kp_factor": list(r.kp_factor) if r.enabled else [1.0, 1.0],
                "kd_factor": list(r.kd_factor) if r.enabled else [1.0, 1.0],
                "delay_s": list(r.step_delay_s) if r.enabled else [0.0, 0.0],
            },
            "recommended_actuator": "pd_1khz",
            "recommended_actuator_doc": (
                "send q_target with kp and kd to the joint drivers, whose PD loops run at >= 1 kHz (vmts sim2sim "
                "--actuator pd_1khz models them); the training's implicit servos are vmts sim2sim's servo"
            ),
        },
        "control_dt_s": env.dt,
        "sim_dt_s": c.sim_dt_s,
        "decimation": c.decimation,
        "observation": _observation_doc(env, method),
        "gait": {
            "period_s": c.gait_period_s,
            "phase": "phase_k = (k * control_dt_s / period_s) mod 1, k = policy steps since the start (0 first)",
            "observation": "[sin(2 pi phase_k), cos(2 pi phase_k)]",
        },
        "commands": {
            "lin_vel_x": list(c.commands.lin_vel_x),
            "lin_vel_y": list(c.commands.lin_vel_y),
            "ang_vel_yaw": list(c.commands.ang_vel_yaw),
            "units": "m/s in the base's yaw frame (x forward, y left), rad/s about the world z axis",
            "scale": list(c.obs_scales.commands),
            "heading_stiffness": c.commands.heading_stiffness,
            "heading": (
                "training commanded a world heading and fed the yaw rate clip(heading_stiffness (heading - yaw), "
                "ang_vel_yaw); "
                "on a robot, command the yaw rate directly"
                if c.commands.heading_command
                else "training drew the yaw rate directly"
            ),
        },
    }
    if method.depth_frames:
        meta |= _vision_doc(env, module)
    if any(g not in ("policy", "proprio_history", "depth") for g in method.actor_groups):
        meta["privileged"] = _privileged_doc(env)
    return meta


def _privileged_doc(env) -> dict:
    """``privileged``: how a simulator computes a teacher's privileged inputs (never a robot: simulation only)."""
    from vmts.terrain.categories import CATEGORY_MAPS, CATEGORY_NAMES
    from vmts.terrain.tile_types import TERRAIN_TYPES

    c = env.cfg
    hm = c.height_map
    names = CATEGORY_NAMES[c.terrain_categories]
    return {
        "use": "simulation only: the simulator's truth, which no robot measures (vmts sim2sim feeds it)",
        "base_lin_vel": {
            "scale": c.obs_scales.lin_vel,
            "formula": "R(quat)^T v_world * scale: the base's linear velocity (m/s) in the base frame",
        },
        "physics_params": {
            "terms": [
                "payload_kg",
                "com_shift_x",
                "com_shift_y",
                "com_shift_z",
                "friction",
                "kp_factor",
                "kd_factor",
                "delay_substeps",
            ],
            "formula": "[payload (kg), 10 * CoM shift (m, base frame), contact friction, kp and kd factors, "
            "action delay (physics steps)]",
            "nominal": [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0],
        },
        "foot_contact": {
            "threshold_n": c.rewards.contact_force_threshold_n,
            "formula": "1 where the foot's normal force, highest over the policy step's physics steps, "
            "exceeds threshold_n, else 0; (left, right)",
        },
        "height_map": {
            "size_x": hm.size_x,
            "size_y": hm.size_y,
            "resolution_m": hm.resolution_m,
            "offset_m": hm.offset_m,
            "clip_m": hm.clip_m,
            "scale": hm.scale,
            "points": "point k = i * size_y + j at (x_i, y_j) = ((i - (size_x - 1) / 2), (j - (size_y - 1) / 2)) "
            "* resolution_m in the base's yaw frame (x forward, y left), turned by the base's yaw only",
            "formula": "clip(base_z - offset_m - h_k, -clip_m, clip_m) * scale, h_k the ground's height (m) "
            "under point k",
            "trained_noise_m": hm.noise_m,
            "trained_shift_m": hm.shift_m,
        },
        "terrain_type": {
            "categories": list(names),
            "type_category": {
                t: names[i] for t, i in zip(TERRAIN_TYPES, CATEGORY_MAPS[c.terrain_categories], strict=True)
            },
            "formula": "one-hot, in categories order, of the category of the ground's tile type",
        },
    }


def _observation_doc(env, method) -> dict:
    """``observation``: o_t's terms with their source, frame, scale and formula."""
    c = env.cfg
    sc = c.obs_scales
    formulas = {
        "base_ang_vel": ("IMU gyro (rad/s), base frame", sc.ang_vel, "gyro * scale"),
        "projected_gravity": (
            "IMU orientation quaternion (w, x, y, z), base to world",
            1.0,
            "R(quat)^T (0, 0, -1): the unit gravity direction in the base frame",
        ),
        "joint_pos": ("joint encoders (rad)", sc.joint_pos, "(q - default_joint_pos_rad) * scale"),
        "joint_vel": ("joint encoders (rad/s)", sc.joint_vel, "dq * scale"),
        "last_action": ("the previous policy output", 1.0, "clip(action_{k-1}, +-action_clip); zeros at k = 0"),
        "commands": ("the velocity command (vx, vy, yaw rate)", None, "command * commands.scale"),
        "gait_phase": ("the gait clock", 1.0, "gait.observation"),
    }
    from vmts.envs.observations import group_layout

    terms = []
    for name, size in group_layout(env, env.obs_groups["policy"]):
        source, scale, formula = formulas[name]
        terms.append({"name": name, "size": size, "source": source, "scale": scale, "formula": formula})
    return {
        "terms": terms,
        "scales": asdict(sc),
        "normalization": "inside the graph (the training's running mean and std): feed the scaled terms",
        "noise": "none at deployment (the training added uniform noise to these terms)",
        "groups": list(method.actor_groups),
    }


def _vision_doc(env, module: Any) -> dict:
    """``history``, ``hidden_state`` and ``depth`` of a vision policy."""
    from vmts.robots.p1 import P1
    from vmts.sensors.depth_camera import focal_from_hfov

    d = env.cfg.depth_camera
    fx = focal_from_hfov(d.width, d.hfov_deg)
    out: dict = {
        "history": {
            "length": d.history_length,
            "order": "oldest first; the last entry is the current o_t",
            "start": "zeros, with the current o_t already in the last entry at the first step (k = 0)",
        }
    }
    if "h_in" in module.input_names:
        out["hidden_state"] = {
            "shape": list(module.get_dummy_inputs()[3].shape),
            "initial": "zeros",
            "feed": "h_in at step k is h_out of step k - 1",
        }
    period, latency = d.update_period_steps, d.latency_frames
    out["depth"] = {
        "frames": d.frames,
        "frame_order": f"oldest first; a frame is held for {period} policy steps",
        "width": d.width,
        "height": d.height,
        "hfov_deg": d.hfov_deg,
        "vfov_deg": math.degrees(2 * math.atan(d.height / (2 * fx))),
        "intrinsics": {"fx": fx, "fy": fx, "cx": (d.width - 1) / 2, "cy": (d.height - 1) / 2},
        "depth": "z-depth along the optical axis (m), not the distance along the ray",
        "clip_m": [d.near_m, d.far_m],
        "invalid_pixels": "a pixel without a return (a D435i's 0, NaN, or beyond far) reads as far_m",
        "normalization": "clip(z, near, far) -> (z - near) / (far - near) - 0.5",
        "noise": (
            f"none at deployment (the training added N(0, ({d.noise_std_m} + "
            f"{d.artifacts.noise_std_per_m2} z^2) m) per frame)"
        ),
        "training_artifacts": {
            "doc": "what the training added per frame, as a real D435i delivers it (no return reads as far_m)",
            **dataclasses.asdict(d.artifacts),
        },
        "update_period_steps": period,
        "latency_frames": latency,
        "timing": (
            "at k = 0 a frame is captured and fills every input frame; then at each k with k % "
            "update_period_steps == 0 a frame is captured and the input gains "
            + ("the frame captured update_period_steps earlier" if latency else "that frame")
            + " (newest last); between those steps the input is held"
        ),
        "camera": {
            "body": "base",
            "mount_pos_m": list(d.mount_pos_m or P1.camera_pos_m),
            "mount_pitch_rad": P1.camera_pitch_rad,
            "optical_axis": "the base's +x axis pitched down by mount_pitch_rad about the base's y axis",
            "image_axes": (
                "camera frame x = optical axis, y = left, z = up (the base's, pitched); column u grows "
                "towards -y (right), row v towards -z (down): row 0 is the top, column 0 the left"
            ),
            "training_randomization": (
                f"mount offset +-{list(d.pos_range_mm)} mm (x, y), pitch +-{d.pitch_range_deg} deg, "
                f"hfov {list(d.hfov_range_deg)} deg"
                if d.randomize
                else "none"
            ),
        },
        "from_a_d435i": (
            "reproject the sensor's depth frame (its own intrinsics) onto this pinhole, nearest pixel, "
            "pixels outside the sensor's view or invalid read as far_m: vmts.deploy.depth.resample_depth"
        ),
    }
    return out
