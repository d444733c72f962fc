"""Faults a long run must survive: preemption signals, NaN actions, exploding physics, noisy libraries."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time

import pytest
import torch

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.training.config import preset
from vmts.training.runner import Trainer, build_algorithm_for


@pytest.mark.slow  # a training in a subprocess, signalled
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_preemption_signal_saves_a_checkpoint_and_exits_nonzero(sig, tmp_path):
    argv = [sys.executable, "-m", "vmts.cli", "train", "--preset", "smoke", "--max-iterations", "100000"]
    argv += ["--log-root", str(tmp_path), "--env.nthread", "1", "--save-interval", "1000"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    deadline = time.time() + 120
    for line in proc.stdout:  # wait until it is training
        lines.append(line)
        if line.startswith("it ") and int(line.split()[1].split("/")[0]) >= 2 or time.time() > deadline:
            break
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, "".join(lines) + out
    assert f"{signal.Signals(sig).name}: saving a checkpoint" in out
    run = next((tmp_path / "smoke").iterdir())
    ckpts = sorted(run.glob("model_*.pt"))
    assert len(ckpts) == 1 and int(ckpts[0].stem.split("_")[1]) >= 2  # saved on the signal, not by interval
    rows = (run / "metrics.csv").read_text().strip().splitlines()
    assert len(rows) - 1 == int(ckpts[0].stem.split("_")[1])  # one row per iteration the checkpoint holds
    assert not list(run.glob("*.tmp"))


def _env(n: int = 4) -> LocomotionEnv:
    return LocomotionEnv(EnvCfg(num_envs=n, nthread=1, seed=3))


def _finite(obs) -> bool:
    return all(torch.isfinite(v).all() for v in obs.values(include_nested=True, leaves_only=True))


def test_nan_action_resets_that_env_only():
    env = _env()
    env.step(torch.zeros(4, 6))
    actions = torch.zeros(4, 6)
    actions[1, 2] = math.nan
    obs, rewards, dones, extras = env.step(actions)
    assert extras["invalid"].tolist() == [False, True, False, False]
    assert dones[1] and not extras["time_outs"][1]
    assert rewards[1] == 0.0 and torch.isfinite(rewards).all() and _finite(obs)
    assert extras["log"]["Episode/nan_resets"] == 1
    assert env.episode_length_buf.tolist() == [2, 0, 2, 2]  # only env 1 was reset
    assert torch.isfinite(env.qpos).all()
    env.close()


def test_exploding_physics_is_reset_without_mujoco_log_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    env = _env()
    env.step(torch.zeros(4, 6))
    env.sim.add_base_velocity(torch.tensor([2]), torch.tensor([[0.0, 0.0, 1e12]]))  # beyond MuJoCo's limit
    with pytest.warns(RuntimeWarning, match="MuJoCo: Nan, Inf or huge value"):
        obs, rewards, dones, extras = env.step(torch.zeros(4, 6))
    assert extras["invalid"].tolist() == [False, False, True, False]
    assert dones[2] and rewards[2] == 0.0 and _finite(obs)
    for _ in range(3):  # the reset env walks on
        obs, rewards, dones, extras = env.step(torch.zeros(4, 6))
        assert not extras["invalid"].any() and torch.isfinite(rewards).all()
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    env.close()


def test_void_transitions_are_masked_out_of_the_ppo_update():
    cfg = preset("smoke")
    cfg.env.nthread, cfg.env.num_envs = 1, 8
    env = LocomotionEnv(cfg.env)
    alg = build_algorithm_for(env, cfg)
    obs = env.get_observations()
    with torch.inference_mode():
        for t in range(cfg.num_steps_per_env):
            actions = alg.act(obs).clone()
            if t == 3:
                actions[0] = math.nan  # what reaches the env (the policy itself is finite)
            obs, rewards, dones, extras = env.step(actions)
            alg.process_env_step(obs, rewards, dones, extras)
        alg.compute_returns(obs)
    st = alg.storage
    assert alg.invalid[:, :, 0].nonzero().tolist() == [[3, 0]]
    assert st.advantages[3, 0, 0] == 0.0 and st.returns[3, 0, 0] == st.values[3, 0, 0]
    valid = st.advantages[~alg.invalid]
    torch.testing.assert_close(valid.mean(), torch.tensor(0.0), atol=1e-5, rtol=0)
    torch.testing.assert_close(valid.std(), torch.tensor(1.0), atol=1e-4, rtol=0)
    losses = alg.update()
    assert all(math.isfinite(v) for v in losses.values())
    assert all(torch.isfinite(p).all() for p in alg.get_policy().parameters())
    env.close()


def test_training_counts_nan_resets(tmp_path, monkeypatch):
    cfg = preset("smoke")
    cfg.env.nthread = 1
    t = Trainer(cfg, run_dir=tmp_path)
    real_step = t.env.step

    def step(actions: torch.Tensor):
        actions = actions.clone()
        actions[:2] = math.nan  # two envs every step
        return real_step(actions)

    monkeypatch.setattr(t.env, "step", step)
    t.learn()
    t.close()
    header, *rows = (tmp_path / "metrics.csv").read_text().strip().splitlines()
    col = header.split(",").index("Episode/nan_resets")
    assert [float(r.split(",")[col]) for r in rows] == [2.0 * cfg.num_steps_per_env] * cfg.max_iterations


def test_warp_initializes_silently():
    code = "from vmts.warp_runtime import init_warp; init_warp()"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stdout == "" and res.stderr == "", res.stdout + res.stderr
