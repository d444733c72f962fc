"""The deploy path: policy.json's reader and the policy runner against the training env."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from vmts.deploy.depth import DepthInput, Intrinsics, normalized_image, resample_depth
from vmts.deploy.metadata import DepthSpec, MetadataError, read_policy_metadata
from vmts.deploy.runner import PolicyRunner, RobotState, projected_gravity
from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.policy import load_policy, load_train_cfg
from vmts.rotations import quat_rotate_inverse
from vmts.sensors.depth_artifacts import DepthArtifactsCfg


def test_projected_gravity_hand_values():
    np.testing.assert_allclose(projected_gravity(np.array([1.0, 0, 0, 0])), [0, 0, -1], atol=1e-7)
    # pitched 90 deg nose down (about +y): the base's +x axis points at the ground
    c = math.cos(math.pi / 4)
    np.testing.assert_allclose(projected_gravity(np.array([c, 0, c, 0])), [1, 0, 0], atol=1e-6)
    q = torch.nn.functional.normalize(torch.tensor([[0.9, 0.1, -0.3, 0.2]]), dim=1)
    expected = quat_rotate_inverse(q, torch.tensor([[0.0, 0.0, -1.0]]))[0].numpy()
    np.testing.assert_allclose(projected_gravity(q[0].numpy() * 2.0), expected, atol=1e-6)  # unnormalized: same
    with pytest.raises(ValueError, match="no rotation"):
        projected_gravity(np.zeros(4))


def test_depth_input_normalizes_invalid_pixels_as_far_and_follows_the_refresh_timing():
    spec = DepthSpec(1, Intrinsics(3, 2, 1.0, 1.0, 1.0, 0.5), 0.0, 2.0, 5, 1, (0.1, 0.0, 0.0), 1.0)
    frame = np.array([[0.0, 1.0, 3.0], [np.nan, 0.5, 2.0]], dtype=np.float32)
    np.testing.assert_allclose(normalized_image(frame, spec), [[0.5, 0.0, 0.5], [0.5, -0.25, 0.5]])
    dep = DepthInput(spec)
    frames = [np.full((2, 3), 0.1 * (k + 1), dtype=np.float32) for k in range(16)]
    seen = []
    for k in range(16):
        assert dep.due(k) == (k % 5 == 0)
        seen.append(float(dep.update(k, frames[k] if dep.due(k) else None)[0, 0, 0, 0]))
    # the frame of step 0 until step 9, then the one captured 5 steps before (latency 1)
    shown = [0] * 10 + [5] * 5 + [10]
    np.testing.assert_allclose(seen, [0.1 * (s + 1) / 2.0 - 0.5 for s in shown], atol=1e-6)
    with pytest.raises(ValueError, match="policy step 15 needs a depth frame"):
        dep.update(15, None)


def test_resample_depth_maps_a_wider_sensor_onto_the_policy_pinhole():
    policy = Intrinsics(4, 4, 2.0, 2.0, 1.5, 1.5)
    sensor = Intrinsics(8, 8, 4.0, 4.0, 3.5, 3.5)  # the same FOV at twice the resolution
    frame = np.arange(64, dtype=np.float32).reshape(8, 8)
    out = resample_depth(frame, sensor, policy)
    # policy pixel u -> ray (u - 1.5) / 2 -> sensor pixel 4 (u - 1.5) / 2 + 3.5 = 2u + 0.5 -> rint
    cols = np.rint(2 * np.arange(4) + 0.5).astype(int)
    np.testing.assert_array_equal(out, frame[np.ix_(cols, cols)])
    narrow = Intrinsics(8, 4, 4.0, 4.0, 3.5, 1.5)  # half the vertical view: outer rows have no return
    out = resample_depth(np.ones((4, 8), dtype=np.float32), narrow, policy)
    assert (out[0] == 0).all() and (out[-1] == 0).all() and (out[1:3] == 1).all()
    with pytest.raises(ValueError, match="expected the sensor's"):
        resample_depth(np.ones((3, 3)), sensor, policy)


def test_reader_names_the_bad_field(policy_exports, tmp_path):
    _, folder = policy_exports["vmts_student"]
    meta = read_policy_metadata(folder)
    assert meta.method == "vmts_student" and meta.depth.intrinsics.width == 24 and meta.history_length == 4
    raw = json.loads((folder / "policy.json").read_text())

    def broken(change) -> str:
        d = json.loads(json.dumps(raw))
        change(d)
        (tmp_path / "policy.json").write_text(json.dumps(d))
        with pytest.raises(MetadataError) as err:
            read_policy_metadata(tmp_path)
        assert "\n" not in str(err.value)
        return str(err.value)

    swapped = ["abad_R", "hip_R", "knee_R", "abad_L", "hip_L", "knee_L"]
    assert "robot.joint_names" in broken(lambda d: d["robot"].__setitem__("joint_names", swapped))
    assert "schema_version" in broken(lambda d: d.pop("schema_version"))
    assert "gait.period_s" in broken(lambda d: d["gait"].pop("period_s"))
    assert "depth.width" in broken(lambda d: d["depth"].__setitem__("width", "wide"))
    assert "inputs[depth].shape" in broken(lambda d: d["depth"].__setitem__("width", 32))
    assert "robot.name" in broken(lambda d: d["robot"].__setitem__("name", "go2"))
    assert "depth.width must be an integer" in broken(lambda d: d["depth"].__setitem__("width", 24.5))
    assert "joint_limits_rad" in broken(lambda d: d["robot"]["joint_limits_rad"][0].__setitem__(0, float("nan")))
    assert "kp_n_m_per_rad must be > 0" in broken(lambda d: d["robot"].__setitem__("kp_n_m_per_rad", 0))
    assert "observation.scales.ang_vel" in broken(lambda d: d["observation"]["scales"].pop("ang_vel"))
    with pytest.raises(MetadataError, match="no such file"):
        read_policy_metadata(tmp_path / "nowhere")


def test_a_teacher_is_refused_by_the_runner_and_so_is_a_graph_of_another_export(policy_exports, tmp_path):
    _, folder = policy_exports["vmts_teacher"]
    with pytest.raises(MetadataError, match="privileged inputs"):
        PolicyRunner(folder)
    _, student = policy_exports["vmts_student"]
    _, blind = policy_exports["blind"]
    (tmp_path / "policy.json").write_text((student / "policy.json").read_text())
    (tmp_path / "policy.onnx").write_bytes((blind / "policy.onnx").read_bytes())
    with pytest.raises(MetadataError, match="are not one export"):
        PolicyRunner(tmp_path)


@pytest.mark.parametrize("method", ["blind", "vmts_student", "pie"])
def test_runner_reproduces_the_training_envs_observations_and_actions(method, policy_exports):
    ckpt, folder = policy_exports[method]
    train_cfg, data = load_train_cfg(ckpt)
    c = train_cfg.env
    c.num_envs, c.nthread, c.noise.enabled = 1, 1, False  # a robot's observation: no training noise
    c.depth_camera.noise_std_m, c.depth_camera.randomize = 0.0, False
    c.depth_camera.artifacts = DepthArtifactsCfg()  # the training's D435i augmentation, like its noise
    env = LocomotionEnv(c)
    policy = load_policy(data, train_cfg, env)
    runner = PolicyRunner(folder)
    obs = env.get_observations()
    worst_obs = worst_action = 0.0
    steps = 0
    for _ in range(40):
        state = RobotState(
            env.joint_pos[0].numpy(),
            env.joint_vel[0].numpy(),
            env.base_quat[0].numpy(),
            env.base_ang_vel_b[0].numpy(),
            env.commands[0].numpy(),
        )
        depth = env.camera.latest[0].numpy() if runner.needs_depth else None
        targets = runner.step(state, depth)
        action = policy(obs)
        for name, value in runner.inputs.items():
            if name != "h_in":
                ref = (obs["policy"] if name == "obs" else obs[name]).numpy()
                worst_obs = max(worst_obs, float(np.abs(value - ref).max()))
        expected = env.default_joint_pos[0] + 0.25 * torch.clamp(action[0], -100, 100)
        worst_action = max(worst_action, float(np.abs(targets - expected.numpy()).max()))
        obs, _, dones, _ = env.step(torch.from_numpy(runner.last_action)[None])  # the runner drives the robot
        policy.reset(dones)
        steps += 1
        if bool(dones[0]):
            runner.reset()
    env.close()
    assert steps == 40 and worst_obs <= 1e-5 and worst_action <= 1e-5, (worst_obs, worst_action)
