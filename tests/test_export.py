"""ONNX export: the graph reproduces the torch policy over a rollout; the metadata matches the env."""

from __future__ import annotations

import json
import math

import numpy as np
import onnxruntime as ort
import pytest
import torch

from vmts.cli import main
from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.policy import load_policy, load_train_cfg
from vmts.robots.p1 import P1
from vmts.training.config import preset
from vmts.training.runner import Trainer
from vmts.training.students import student_train_cfg


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """A VMTS teacher and its depth student, one smoke iteration each."""
    cfg = preset("smoke")
    cfg.env.terrain.kind = "curriculum"
    cfg.env.terrain.num_levels, cfg.env.terrain.num_cols, cfg.env.nthread = 2, 7, 1
    cfg.method, cfg.max_iterations = "vmts_teacher", 1
    t = Trainer(cfg, run_dir=tmp_path_factory.mktemp("teacher"))
    teacher = t.learn()
    t.close()
    s = student_train_cfg("vmts_student", str(teacher))
    s.env.num_envs, s.env.nthread = 4, 1
    s.env.depth_camera.width, s.env.depth_camera.height, s.env.depth_camera.history_length = 24, 16, 4
    s.max_iterations, s.num_steps_per_env, s.student.gradient_length, s.max_minutes = 1, 8, 8, 0.0
    t = Trainer(s, run_dir=tmp_path_factory.mktemp("student"))
    student = t.learn()
    t.close()
    return {"vmts_teacher": teacher, "vmts_student": student}


def _export(ckpt, out) -> dict:
    assert main(["export", "--checkpoint", str(ckpt), "--output", str(out)]) == 0
    return json.loads((out / "policy.json").read_text())


@pytest.mark.parametrize("method", ["vmts_teacher", "vmts_student"])
def test_onnx_matches_torch_over_a_100_step_rollout(method, checkpoints, tmp_path):
    meta = _export(checkpoints[method], tmp_path)
    session = ort.InferenceSession(str(tmp_path / "policy.onnx"))
    assert [i.name for i in session.get_inputs()] == [i["name"] for i in meta["inputs"]]
    train_cfg, data = load_train_cfg(checkpoints[method])
    train_cfg.env.num_envs, train_cfg.env.nthread = 1, 1
    env = LocomotionEnv(train_cfg.env)
    policy = load_policy(data, train_cfg, env)
    obs = env.get_observations()
    h = np.zeros(meta["hidden_state"]["shape"] if "hidden_state" in meta else [1], dtype=np.float32)
    worst = 0.0
    for _ in range(100):
        a = policy(obs)
        if method == "vmts_student":
            feed = {
                "obs": obs["policy"].numpy(),
                "proprio_history": obs["proprio_history"].numpy(),
                "depth": obs["depth"].numpy(),
                "h_in": h,
            }
            a_onnx, h = session.run(None, feed)
        else:
            groups = [entry["group"] for entry in meta["inputs"][0]["layout"]]
            x = torch.cat([obs[g] for g in dict.fromkeys(groups)], dim=-1).numpy()
            (a_onnx,) = session.run(None, {"obs": x})
        worst = max(worst, float(np.abs(a_onnx - a.numpy()).max()))
        obs, _, dones, _ = env.step(a)
        policy.reset(dones)
        if bool(dones[0]):
            h = np.zeros_like(h)
    env.close()
    assert worst <= 1e-5


def test_metadata_matches_the_env_config(checkpoints, tmp_path):
    meta = _export(checkpoints["vmts_student"], tmp_path)
    train_cfg, _ = load_train_cfg(checkpoints["vmts_student"])
    c, d = train_cfg.env, train_cfg.env.depth_camera
    assert meta["robot"]["joint_names"] == list(P1.joint_names)
    assert meta["robot"]["default_joint_pos_rad"] == list(P1.default_joint_pos_rad)
    assert meta["robot"]["action_scale"] == P1.action_scale and meta["robot"]["kp_n_m_per_rad"] == P1.kp_n_per_rad
    assert meta["control_dt_s"] == pytest.approx(c.sim_dt_s * c.decimation)
    assert meta["schema_version"] == 2 and meta["history"]["length"] == d.history_length == 4
    assert (meta["depth"]["width"], meta["depth"]["height"]) == (24, 16)
    assert meta["depth"]["clip_m"] == [d.near_m, d.far_m]
    assert meta["inputs"][2]["shape"] == [1, 1, 16, 24] and meta["inputs"][1]["shape"] == [1, 4, 29]
    assert sum(e["size"] for e in meta["inputs"][0]["layout"]) == 29
    assert meta["observation"]["scales"]["joint_vel"] == c.obs_scales.joint_vel
    assert [t["name"] for t in meta["observation"]["terms"]] == [e["term"] for e in meta["inputs"][0]["layout"]]
    assert meta["robot"]["joint_limits_rad"][0] == pytest.approx([-0.38397, 1.39626])  # abad_L in p1.xml
    fx = 12 / math.tan(math.radians(43.5))  # 24 pixels across 87 deg
    assert meta["depth"]["vfov_deg"] == pytest.approx(2 * math.degrees(math.atan(8 / fx)))  # 16 pixels down
