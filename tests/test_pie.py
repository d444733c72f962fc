"""PIE: the actor's estimator heads and losses, the stored next frame, and a run through train, eval and export."""

from __future__ import annotations

import json

import numpy as np
import onnxruntime as ort
import pytest
import torch
from tensordict import TensorDict

from vmts.cli import main
from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.policy import load_policy, load_train_cfg
from vmts.policies.pie import NEXT_KEY, NEXT_VALID_KEY, PIEActor
from vmts.training.config import preset
from vmts.training.runner import Trainer

B, L, D = 8, 10, 29
GAUSS = {"class_name": "GaussianDistribution", "init_std": 1.0}


def _obs(seed: int = 0, next_frame: bool = True) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    groups = {
        "policy": torch.randn(B, D, generator=g),
        "proprio_history": torch.randn(B, L, D, generator=g),
        "depth": torch.rand(B, 2, 40, 64, generator=g) - 0.5,
        "estimator_targets": torch.randn(B, 5, generator=g),
        "height_map": torch.randn(B, 121, generator=g),
    }
    if next_frame:
        groups[NEXT_KEY] = torch.randn(B, D, generator=g)
        groups[NEXT_VALID_KEY] = (torch.arange(B) % 2 == 0).float()[:, None]
    return TensorDict(groups, batch_size=[B])


def _actor(obs: TensorDict) -> PIEActor:
    groups = {"actor": ["policy", "proprio_history", "depth"]}
    return PIEActor(obs, groups, "actor", 6, (32, 32), distribution_cfg=GAUSS)


def test_shapes_and_estimates():
    obs = _obs()
    actor = _actor(obs)
    actor.eval()
    with torch.no_grad():
        assert actor(obs).shape == (B, 6)
    assert actor.last_estimates["velocity"].shape == (B, 3) and actor.last_estimates["clearance"].shape == (B, 2)
    assert actor.depth_encoder.image_shape == (2, 40, 64)


def test_kl_and_masked_next_frame_against_hand_values():
    obs = _obs()
    actor = _actor(obs)
    v = obs["estimator_targets"][:, :3].clone()  # perfect estimates: both regressions are 0
    c = obs["estimator_targets"][:, 3:5].clone()
    mu, log_var = torch.ones(B, 16), torch.zeros(B, 16)  # KL per sample = 0.5 * sum(mu^2) = 8
    t = torch.zeros(B, 16)
    actor.loss_weights = dict.fromkeys(actor.loss_weights, 0.0) | {"kl": 1.0}
    assert float(actor.estimator_loss(obs, v, c, mu, log_var, t)) == pytest.approx(8.0)
    parts = actor.pop_estimator_losses()
    assert parts["pie_velocity"] == 0.0 and parts["pie_clearance"] == 0.0 and parts["pie_kl"] == pytest.approx(8.0)
    # the next-frame term averages the valid rows only: corrupting an invalid row's target changes nothing
    actor.loss_weights = dict.fromkeys(actor.loss_weights, 0.0) | {"next_frame": 1.0}
    torch.manual_seed(0)
    a = float(actor.estimator_loss(obs, v, c, mu, torch.full((B, 16), -30.0), t))
    obs[NEXT_KEY][1] += 100.0
    torch.manual_seed(0)
    b = float(actor.estimator_loss(obs, v, c, mu, torch.full((B, 16), -30.0), t))
    assert a == pytest.approx(b)


def test_estimator_losses_reach_every_head_and_decoder():
    obs = _obs()
    actor = _actor(obs)
    actor.train()
    actor(obs, stochastic_output=True)
    actor.get_output_log_prob(torch.zeros(B, 6)).sum().backward()
    for name in ("depth_encoder", "history_encoder", "velocity_head", "clearance_head", "vae_head", "terrain_head"):
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in getattr(actor, name).parameters()), name
    for name in ("next_frame_decoder", "height_map_decoder"):  # only the estimator loss reaches the decoders
        assert all(p.grad is not None for p in getattr(actor, name).parameters()), name


def test_acting_needs_no_targets():
    obs = _obs(next_frame=False).exclude("estimator_targets", "height_map")
    actor = _actor(_obs())
    actor.train()
    assert actor(obs).shape == (B, 6)  # no target groups: no estimator loss, no error


@pytest.fixture(scope="module")
def pie_run(tmp_path_factory):
    cfg = preset("smoke")
    cfg.method = "pie"
    cfg.env.terrain.kind = "curriculum"
    cfg.env.terrain.num_levels, cfg.env.terrain.num_cols, cfg.env.nthread = 2, 7, 1
    cfg.env.num_envs = 4
    cfg.env.depth_camera.width, cfg.env.depth_camera.height, cfg.env.depth_camera.history_length = 24, 16, 4
    cfg.max_iterations = 2
    run = tmp_path_factory.mktemp("pie")
    t = Trainer(cfg, run_dir=run)
    alg = t.alg
    last = t.learn()
    t.close()
    return run, last, alg


def test_the_trainer_turns_the_two_frame_camera_on_and_logs_the_estimators(pie_run):
    run, last, _ = pie_run
    cfg, _ = load_train_cfg(last)
    assert cfg.env.depth_camera.enabled and cfg.env.depth_camera.frames == 2
    header = (run / "metrics.csv").read_text().splitlines()[0].split(",")
    for term in ("velocity", "clearance", "kl", "height_map", "next_frame"):
        assert f"loss/pie_{term}" in header


def test_stored_next_frame_is_the_next_steps_o_t(pie_run):
    _, _, alg = pie_run
    st = alg.storage
    obs = st.observations
    # the last update cleared the step counter but kept the rollout: o_{t+1} of step t is obs[t + 1]
    valid = obs[NEXT_VALID_KEY][:-1, :, 0].bool()
    torch.testing.assert_close(obs[NEXT_KEY][:-1][valid], obs["policy"][1:][valid])
    assert torch.equal(valid, ~st.dones[:-1, :, 0].bool())


def test_round_trip_and_onnx_export(pie_run, tmp_path):
    _, last, _ = pie_run
    assert main(["export", "--checkpoint", str(last), "--output", str(tmp_path)]) == 0
    meta = json.loads((tmp_path / "policy.json").read_text())
    assert [i["name"] for i in meta["inputs"]] == ["obs", "proprio_history", "depth"]
    assert meta["depth"]["frames"] == 2 and "hidden_state" not in meta
    session = ort.InferenceSession(str(tmp_path / "policy.onnx"))
    train_cfg, data = load_train_cfg(last)
    train_cfg.env.num_envs = 1
    env = LocomotionEnv(train_cfg.env)
    policy = load_policy(data, train_cfg, env)
    obs, worst = env.get_observations(), 0.0
    for _ in range(30):
        a = policy(obs)
        feed = {k: obs[k].numpy() for k in ("proprio_history", "depth")} | {"obs": obs["policy"].numpy()}
        (a_onnx,) = session.run(None, feed)
        worst = max(worst, float(np.abs(a_onnx - a.numpy()).max()))
        obs, _, dones, _ = env.step(a)
        policy.reset(dones)
    env.close()
    assert worst <= 1e-5


def test_estimator_accuracy_on_a_held_out_rollout(pie_run, policy_exports):
    from vmts.evaluation.estimators import estimator_accuracy

    _, last, _ = pie_run
    acc = estimator_accuracy(str(last), num_envs=4, duration_s=0.2, level=1)
    assert acc["robot_steps"] > 0
    for k in ("velocity_m_s", "clearance_m", "height_map_m"):
        assert acc[f"{k}_rmse"] >= 0 and acc[f"{k}_zero_estimate_rmse"] >= 0
    with pytest.raises(ValueError, match="estimators are PIE's"):
        estimator_accuracy(str(policy_exports["blind"][0]))  # a tiny Blind checkpoint of the session
