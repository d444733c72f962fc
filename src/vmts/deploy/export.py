"""``vmts export``: a checkpoint as ONNX plus a JSON of everything a robot needs to run it.

Any method exports: feed-forward actors (Blind, the teachers) take the concatenation of their
observation groups as one input ``obs`` [1, D]; the depth students take ``obs`` [1, 29],
``proprio_history`` [1, L, 29], ``depth`` [1, 1, H, W] and their GRU state ``h_in`` [1, 1, Hd] and
return ``actions`` and ``h_out`` (feed ``h_out`` back; zeros at start); PIE takes ``obs``,
``proprio_history`` and its 2 depth frames ``depth`` [1, 2, H, W]. The observation normalizer
is inside the graph, so the inputs are the env's scaled observations. ``policy.json`` holds the
joint order, default pose, action scale, PD gains, control period, the observation layout with
its scales, the history length, the depth image size, intrinsics, clip range and normalization.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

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
        ValueError: a bad checkpoint or output folder (named).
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
        actor = load_policy(data, train_cfg, env).actor
        module = actor.as_onnx(verbose=False).eval()
        meta = deployment_metadata(env, train_cfg, module, data)
    finally:
        env.close()
    out.mkdir(parents=True, exist_ok=True)
    onnx_path = out / "policy.onnx"
    write_onnx(module, onnx_path)
    json_path = atomic_write_text(out / "policy.json", json.dumps(meta, indent=2) + "\n")
    return {"onnx": onnx_path, "json": json_path}


def write_onnx(module: torch.nn.Module, path: Path) -> None:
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


def deployment_metadata(env, train_cfg, module: torch.nn.Module, data: dict) -> dict:  # noqa: ANN001
    """Everything besides the graph that a robot needs to run the policy."""
    from vmts.envs.observations import group_layout
    from vmts.robots.p1 import P1
    from vmts.sensors.depth_camera import focal_from_hfov
    from vmts.training.methods import get_method

    method = get_method(train_cfg.method)
    c = env.cfg
    inputs = []
    for name, tensor in zip(module.input_names, module.get_dummy_inputs(), strict=True):
        entry: dict = {"name": name, "shape": list(tensor.shape)}
        if name == "obs":
            groups = ["policy"] if method.depth_frames else list(method.actor_groups)
            entry["layout"] = [
                {"group": g, "term": t, "size": k} for g in groups for t, k in group_layout(env, env.obs_groups[g])
            ]
        inputs.append(entry)
    meta = {
        "method": train_cfg.method,
        "iteration": int(data["iter"]),
        "onnx_opset": ONNX_OPSET,
        "inputs": inputs,
        "outputs": [{"name": n} for n in module.output_names],
        "observation_normalization": "inside the graph (the training's running mean and std)",
        "observation_scales": asdict(c.obs_scales),
        "gait_period_s": c.gait_period_s,
        "robot": {
            "name": c.robot,
            "joint_names": list(P1.joint_names),
            "default_joint_pos_rad": list(P1.default_joint_pos_rad),
            "action_scale": P1.action_scale,
            "joint_target": "default_joint_pos_rad + action_scale * clip(action, -action_clip, action_clip)",
            "action_clip": 100.0,
            "kp_n_m_per_rad": P1.kp_n_per_rad,
            "kd_n_m_s_per_rad": P1.kd_n_s_per_rad,
            "effort_limit_n_m": P1.effort_limit_nm,
        },
        "control_dt_s": env.dt,
        "sim_dt_s": c.sim_dt_s,
        "decimation": c.decimation,
    }
    if method.depth_frames:
        d = c.depth_camera
        fx = focal_from_hfov(d.width, d.hfov_deg)
        meta["history_length"] = d.history_length
        meta["history_order"] = "oldest first; the last frame is the current o_t"
        if "h_in" in module.input_names:
            meta["hidden_state_shape"] = list(module.get_dummy_inputs()[3].shape)
        meta["depth"] = {
            "frames": d.frames,
            "frame_order": "oldest first; a frame is held for update_period_steps policy steps",
            "width": d.width,
            "height": d.height,
            "hfov_deg": d.hfov_deg,
            "vfov_deg": math.degrees(2 * math.atan(d.height / (2 * fx))),
            "intrinsics": {"fx": fx, "fy": fx, "cx": (d.width - 1) / 2, "cy": (d.height - 1) / 2},
            "depth": "z-depth along the optical axis (m)",
            "clip_m": [d.near_m, d.far_m],
            "normalization": "clip(z, near, far) -> (z - near) / (far - near) - 0.5",
            "update_period_steps": d.update_period_steps,
            "latency_frames": d.latency_frames,
            "mount_pos_m": list(d.mount_pos_m or P1.camera_pos_m),
            "mount_pitch_rad": P1.camera_pitch_rad,
        }
    return meta
