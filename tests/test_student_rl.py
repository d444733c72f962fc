"""The student's RL term: GAE, the clipped surrogate and the Gaussian by hand; the buffers; a run that uses it."""

from __future__ import annotations

import math
import re

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from vmts.algorithms.student_rl import (
    StudentReturns,
    clipped_surrogate,
    gaussian_log_prob,
    generalised_advantages,
)
from vmts.envs.locomotion import LocomotionEnv
from vmts.errors import ConfigError
from vmts.training.checkpoint import load_checkpoint, slim_checkpoint
from vmts.training.config import preset, validate_train_cfg
from vmts.training.runner import Trainer, build_algorithm_for
from vmts.training.students import load_teacher, student_train_cfg


def test_generalised_advantages_by_hand():
    """gamma 0.9, lambda 0.5: delta_1 = 2 + 0.9 * 2 - 1 = 2.8; delta_0 = 1 + 0.9 * 1 - 0.5 = 1.4,
    A_0 = 1.4 + 0.45 * 2.8 = 2.66; returns = A + V."""
    rewards, values = torch.tensor([[1.0], [2.0]]), torch.tensor([[0.5], [1.0]])
    returns, adv = generalised_advantages(rewards, values, torch.zeros(2, 1), torch.tensor([2.0]), 0.9, 0.5)
    torch.testing.assert_close(adv, torch.tensor([[2.66], [2.8]]))
    torch.testing.assert_close(returns, torch.tensor([[3.16], [3.8]]))


def test_generalised_advantages_stop_at_an_episode_end():
    """An episode ending at step 0 takes neither V_1 nor A_1: A_0 = r_0 - V_0 = 0.5."""
    rewards, values = torch.tensor([[1.0], [2.0]]), torch.tensor([[0.5], [1.0]])
    dones = torch.tensor([[1.0], [0.0]])
    _, adv = generalised_advantages(rewards, values, dones, torch.tensor([2.0]), 0.9, 0.5)
    torch.testing.assert_close(adv, torch.tensor([[0.5], [2.8]]))
    with pytest.raises(ConfigError, match=re.escape("last_values [B]; got [2, 1], [2, 1], [2, 1] and [2]")):
        generalised_advantages(rewards, values, dones, torch.tensor([2.0, 1.0]), 0.9, 0.5)


def test_clipped_surrogate_by_hand():
    """Ratio 1.5, clip 0.2: A = 1 keeps min(1.5, 1.2) = 1.2, A = -1 keeps min(-1.5, -1.2) = -1.5; loss = 0.15."""
    log_prob = torch.full((2,), math.log(1.5))
    loss = clipped_surrogate(log_prob, torch.zeros(2), torch.tensor([1.0, -1.0]), 0.2)
    assert loss.item() == pytest.approx(0.15)
    assert clipped_surrogate(torch.zeros(3), torch.zeros(3), torch.tensor([1.0, 2.0, 3.0]), 0.2).item() == -2.0


def test_gaussian_log_prob_by_hand():
    """log N(1; 0, 1) + log N(0; 0, 2^2) = -1/2 - log 2 - log(2 pi)."""
    lp = gaussian_log_prob(torch.tensor([[1.0, 0.0]]), torch.zeros(1, 2), torch.tensor([[1.0, 2.0]]))
    assert lp.item() == pytest.approx(-0.5 - math.log(2.0) - math.log(2 * math.pi))


class _ConstantCritic(nn.Module):
    """V(o) = 2 for every robot (a learnable offset, so the critic's update has a parameter)."""

    def __init__(self) -> None:
        super().__init__()
        self.offset = nn.Parameter(torch.tensor(2.0))

    def forward(self, obs: TensorDict) -> torch.Tensor:
        return self.offset.expand(obs["critic"].shape[0], 1)


def test_the_buffers_bootstrap_time_outs_and_leave_void_steps_out():
    """One step of 3 robots with V = 2, gamma 0.5, lambda 1: a time-out adds gamma V = 1 to its reward; a
    void step gets advantage 0 and return V; the critic regresses on the valid returns only."""
    returns = StudentReturns(_ConstantCritic(), 1, 3, 2, 0.5, 1.0, 0.2, 0.1, 0.0, "cpu")
    obs = TensorDict({"critic": torch.zeros(3, 4)}, batch_size=[3])
    with torch.inference_mode():  # as in the trainer's rollouts
        returns.record_action(obs, torch.zeros(3, 2), torch.zeros(3, 2), torch.ones(1, 2))
        extras = {"time_outs": torch.tensor([False, True, False]), "invalid": torch.tensor([False, False, True])}
        returns.record_step(torch.tensor([1.0, 1.0, 5.0]), torch.tensor([False, True, True]), extras)
        returns.compute_returns(obs)
    torch.testing.assert_close(returns.rewards[0], torch.tensor([1.0, 2.0, 0.0]))
    # robot 0 goes on: 1 + 0.5 * 2 = 2 (A 0); robot 1 ends by time-out: 2 (A 0); robot 2 is void: V
    torch.testing.assert_close(returns.returns[0], torch.tensor([2.0, 2.0, 2.0]))
    assert returns.advantages[0, 2].item() == 0.0
    assert returns.stds.shape == (1, 3, 2)
    assert returns.log_probs[0, 0].item() == pytest.approx(-math.log(2 * math.pi))
    loss = returns.update_critic(TensorDict({"critic": torch.zeros(1, 3, 4)}, batch_size=[1, 3]))
    assert loss == pytest.approx(0.0)
    assert returns.step == 0
    with pytest.raises(ConfigError, match=re.escape("needs gamma in [0, 1], got 1.5")):
        StudentReturns(_ConstantCritic(), 1, 3, 2, 1.5, 1.0, 0.2, 0.1, 0.0, "cpu")


@pytest.mark.parametrize(
    ("settings", "words"),
    [
        ({"rl_coef": -0.1}, "student.rl_coef must be >= 0, got -0.1"),
        ({"rl_coef": 0.1, "rollout_noise": False}, "student.rl_coef 0.1 scores the student's own sampled actions"),
        ({"rl_coef": 0.1, "teacher_rollout_fraction": 0.25}, "student.teacher_rollout_fraction 0 (got 0.25)"),
    ],
)
def test_bad_rl_settings_are_refused(settings, words):
    cfg = preset("smoke")
    for name, value in settings.items():
        setattr(cfg.student, name, value)
    with pytest.raises(ConfigError, match=re.escape(words)):
        validate_train_cfg(cfg)


@pytest.fixture(scope="module")
def teacher(tmp_path_factory):
    """A VMTS teacher checkpoint, one smoke iteration on a small curriculum."""
    cfg = preset("smoke")
    cfg.method, cfg.max_iterations = "vmts_teacher", 1
    cfg.env.terrain.kind = "curriculum"
    cfg.env.terrain.num_levels, cfg.env.terrain.num_cols = 2, 7
    cfg.env.nthread = 1
    t = Trainer(cfg, run_dir=tmp_path_factory.mktemp("teacher"))
    path = str(t.learn())
    t.close()
    return path


def _student_cfg(teacher: str, rl_coef: float):
    cfg = student_train_cfg("vmts_student", teacher)
    cfg.env.num_envs, cfg.env.nthread = 4, 1
    cfg.env.depth_camera.width, cfg.env.depth_camera.height = 24, 16
    cfg.max_iterations, cfg.num_steps_per_env, cfg.save_interval = 2, 8, 1
    cfg.student.gradient_length, cfg.student.rl_coef = 8, rl_coef
    cfg.max_minutes = 0.0
    return cfg


def _one_update(cfg) -> torch.Tensor:
    """The student's parameters after a 4-step rollout and one update, from fixed seeds."""
    env = LocomotionEnv(cfg.env)
    torch.manual_seed(0)
    alg = build_algorithm_for(env, cfg)
    load_teacher(alg, env, cfg)
    obs = env.get_observations()
    torch.manual_seed(1)
    with torch.inference_mode():
        for _ in range(cfg.num_steps_per_env):
            obs, rewards, dones, extras = env.step(alg.act(obs))
            alg.process_env_step(obs, rewards, dones, extras)
        alg.compute_returns(obs)
    alg.update()
    env.close()
    return torch.cat([p.detach().flatten() for p in alg.student.parameters()])


def test_the_rl_term_moves_the_update_and_zero_leaves_it(teacher):
    cfg = _student_cfg(teacher, 0.0)
    cfg.num_steps_per_env = cfg.student.gradient_length = 4
    plain = _one_update(cfg)
    cfg.student.rl_coef = 1.0
    assert not torch.allclose(_one_update(cfg), plain)
    cfg.student.rl_coef = 0.0
    torch.testing.assert_close(_one_update(cfg), plain)


def test_a_student_run_with_the_rl_term_starts_from_the_teachers_critic_logs_and_resumes(teacher, tmp_path):
    cfg = _student_cfg(teacher, 0.5)
    t = Trainer(cfg, run_dir=tmp_path / "run")
    theirs = load_checkpoint(teacher)["critic_state_dict"]
    returns = t.alg.returns
    assert returns is not None
    for k, v in returns.critic.state_dict().items():
        torch.testing.assert_close(v, theirs[k])
    last = t.learn()
    t.close()
    data = load_checkpoint(last)
    assert not torch.allclose(data["critic_state_dict"]["mlp.0.weight"], theirs["mlp.0.weight"])  # it learned
    assert "critic_optimizer_state_dict" in data
    header = (tmp_path / "run" / "metrics.csv").read_text().splitlines()[0].split(",")
    assert {"rl_surrogate", "value_function", "behavior"} <= {h.split("/")[-1] for h in header}
    cfg.max_iterations, cfg.resume = 3, str(last)
    t = Trainer(cfg, run_dir=tmp_path / "run")
    assert t.alg.returns is not None
    for k, v in t.alg.returns.critic.state_dict().items():  # the resumed critic is the checkpoint's
        torch.testing.assert_close(v, data["critic_state_dict"][k])
    t.learn()
    t.close()
    slim_checkpoint(tmp_path / "run" / "model_3.pt")
    slim = load_checkpoint(tmp_path / "run" / "model_3.pt")
    assert "critic_optimizer_state_dict" not in slim and "critic_state_dict" in slim


def test_a_student_distilled_without_the_term_fine_tunes_with_it_from_the_teachers_critic(teacher, tmp_path):
    cfg = _student_cfg(teacher, 0.0)
    cfg.max_iterations = 1
    t = Trainer(cfg, run_dir=tmp_path / "plain")
    plain = t.learn()
    t.close()
    assert "critic_state_dict" not in load_checkpoint(plain)
    cfg.student.rl_coef, cfg.init_from = 0.5, str(plain)
    t = Trainer(cfg, run_dir=tmp_path / "fine_tune")
    theirs = load_checkpoint(teacher)["critic_state_dict"]
    assert t.alg.returns is not None
    for k, v in t.alg.returns.critic.state_dict().items():
        torch.testing.assert_close(v, theirs[k])
    t.learn()
    t.close()
