"""The student's own return beside its imitation loss: PPO's clipped surrogate with a privileged critic.

Not the paper's (its student only imitates); off unless ``student.rl_coef`` > 0. DAgger teaches the
student its teacher's action in every state it visits; where the student cannot tell apart states
the teacher can (the riser under a foot its camera no longer sees, a friction it is never told),
the action MSE's answer is the teacher's mean over them, which may fail in all of them. The
student's own return says which of its actions keep it walking. Adding a policy-gradient term to an
imitation loss is DAPG's (Rajeswaran et al. 2018) and teacher-guided RL's (Shenfeld et al. 2023);
the value function sees the privileged observations the student lacks (an asymmetric critic,
Pinto et al. 2018) and starts from the teacher's critic, trained on the same rewards:

    L = L_distillation + rl_coef * L_clip,   L_clip = -mean_b min(r_b A_b, clip(r_b, 1 - eps, 1 + eps) A_b)

with r_b = pi(a_b | o_b) / pi_old(a_b | o_b) the ratio of the student's Gaussian at update and at
collection, and A_b the generalised advantage estimate (Schulman et al. 2016) of the collected
rollout, normalised over its valid steps. The Gaussian's std is the one the student collected
with (its teacher's): the surrogate moves the mean only, as the imitation loss does. With one pass
over a rollout and one window per rollout (the student's defaults) the update is taken at ratio 1,
so the surrogate's value is 0, the clip never binds, and its gradient is the policy gradient
mean_b A_b grad log pi(a_b | o_b); the clip matters from a second pass or window on.

This module holds the pure functions (tested against hand-computed values) and the rollout
buffers; :class:`~vmts.algorithms.distillation.BarlowTwinsDistillation` calls them.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict
from torch import nn

from vmts.errors import ConfigError


def generalised_advantages(
    rewards: torch.Tensor,
    values: torch.Tensor,
    dones: torch.Tensor,
    last_values: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """GAE(gamma, lambda) of one rollout: (returns, advantages), both [T, B].

    delta_t = r_t + gamma (1 - d_t) V_{t+1} - V_t and A_t = delta_t + gamma lambda (1 - d_t) A_{t+1},
    with V_T = ``last_values`` (the state after the rollout); returns = A + V. A step whose episode
    ended by time-out should carry its bootstrap in ``rewards`` already (rsl_rl's convention).

    Args:
        rewards: [T, B] rewards of each step.
        values: [T, B] V(s_t) of each step's state.
        dones: [T, B] whether the episode ended at the step (1) or goes on (0).
        last_values: [B] V of the state after the last step.
        gamma: Discount per step.
        lam: GAE's lambda.
    """
    if rewards.shape != values.shape or rewards.shape != dones.shape or last_values.shape != rewards.shape[1:]:
        raise ConfigError(
            f"GAE needs rewards, values and dones of one shape [T, B] and last_values [B]; got "
            f"{list(rewards.shape)}, {list(values.shape)}, {list(dones.shape)} and {list(last_values.shape)}"
        )
    not_done = 1.0 - dones.float()
    advantages = torch.zeros_like(rewards)
    next_values, next_advantage = last_values, torch.zeros_like(last_values)
    for t in reversed(range(rewards.shape[0])):
        delta = rewards[t] + gamma * not_done[t] * next_values - values[t]
        next_advantage = delta + gamma * lam * not_done[t] * next_advantage
        advantages[t] = next_advantage
        next_values = values[t]
    return advantages + values, advantages


def clipped_surrogate(
    log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantages: torch.Tensor, clip: float
) -> torch.Tensor:
    """[] PPO's clipped surrogate loss, -mean min(r A, clip(r, 1 - clip, 1 + clip) A), r = exp(log_prob - old).

    Args:
        log_prob: [B] log pi(a | o) now (with its graph).
        old_log_prob: [B] log pi(a | o) when the action was taken.
        advantages: [B] the actions' advantages.
        clip: epsilon, the ratio's clipping range.
    """
    ratio = torch.exp(log_prob - old_log_prob)
    return -torch.min(ratio * advantages, torch.clamp(ratio, 1.0 - clip, 1.0 + clip) * advantages).mean()


def gaussian_log_prob(actions: torch.Tensor, mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """[B] log-density of ``actions`` [B, A] under independent Gaussians N(mean, std^2) [B, A], summed over A."""
    var = std.square()
    return (-(actions - mean).square() / (2 * var) - std.log() - 0.5 * math.log(2 * math.pi)).sum(-1)


class StudentReturns:
    """The critic and the rollout buffers of the student's RL term.

    Args:
        critic: V(o) on the privileged observations (rsl_rl's ``MLPModel`` with one output), started
            from the teacher's critic; its observation normalizer stays the teacher's.
        num_steps: T, steps per rollout.
        num_envs: B, robots.
        num_actions: A, actions per robot.
        gamma: Discount per step (the teacher's PPO setting).
        lam: GAE's lambda (the teacher's PPO setting).
        clip: PPO's ratio clipping range (the teacher's PPO setting).
        learning_rate: Adam's rate for the critic.
        max_grad_norm: Gradient clipping of the critic's update.
        device: Torch device of the buffers.
    """

    def __init__(
        self,
        critic: nn.Module,
        num_steps: int,
        num_envs: int,
        num_actions: int,
        gamma: float,
        lam: float,
        clip: float,
        learning_rate: float,
        max_grad_norm: float,
        device: str | torch.device,
    ) -> None:
        for name, value in (("gamma", gamma), ("lam", lam)):
            if not 0.0 <= value <= 1.0:
                raise ConfigError(f"the student's RL term needs {name} in [0, 1], got {value!r}")
        if not clip > 0:
            raise ConfigError(f"the student's RL term needs a clip range > 0, got {clip!r}")
        self.critic = critic.to(device)
        self.optimizer = torch.optim.Adam(self.critic.parameters(), lr=learning_rate)
        self.gamma, self.lam, self.clip, self.max_grad_norm = float(gamma), float(lam), float(clip), max_grad_norm
        shape = (num_steps, num_envs)
        self.values = torch.zeros(shape, device=device)
        """[T, B] V of each collected state."""
        self.log_probs = torch.zeros(shape, device=device)
        """[T, B] log pi_old of each collected action."""
        self.stds = torch.zeros(num_steps, num_envs, num_actions, device=device)
        """[T, B, A] the std each action was sampled with."""
        self.rewards = torch.zeros(shape, device=device)
        """[T, B] rewards, time-outs bootstrapped with gamma V."""
        self.dones = torch.zeros(shape, device=device)
        """[T, B] 1 where the episode ended at the step."""
        self.valid = torch.ones(shape, dtype=torch.bool, device=device)
        """[T, B] False where the env flagged the step void (its NaN guard): no gradient from it."""
        self.returns = torch.zeros(shape, device=device)
        self.advantages = torch.zeros(shape, device=device)
        self.step = 0

    def record_action(self, obs: TensorDict, actions: torch.Tensor, mean: torch.Tensor, std: torch.Tensor) -> None:
        """Store V(o), log pi_old(a | o) and the std of the step's sampled actions [B, A].

        The buffers are filled in place (``copy_``): the rollout runs under ``torch.inference_mode``
        and the update, outside it, takes gradients through products with them.
        """
        t = self.step
        self.values[t].copy_(self.critic(obs).view(-1))
        self.log_probs[t].copy_(gaussian_log_prob(actions, mean, std))
        self.stds[t].copy_(std.expand_as(actions))

    def record_step(self, rewards: torch.Tensor, dones: torch.Tensor, extras: dict) -> None:
        """Store the step's rewards [B] (time-outs bootstrapped with gamma V) and ends [B]; advance."""
        t = self.step
        rewards = rewards.view(-1).float()
        time_outs = extras.get("time_outs")
        if time_outs is not None:
            rewards = rewards + self.gamma * self.values[t] * time_outs.view(-1).float()
        invalid = extras.get("invalid")
        self.valid[t].copy_(torch.ones_like(self.valid[t]) if invalid is None else ~invalid.view(-1).bool())
        self.rewards[t].copy_(torch.where(self.valid[t], rewards, 0.0))
        self.dones[t].copy_(dones.view(-1).float())
        self.step += 1

    def compute_returns(self, last_obs: TensorDict) -> None:
        """GAE over the stored rollout, the advantages normalised over its valid steps (void steps: 0)."""
        last_values = self.critic(last_obs).view(-1)
        returns, advantages = generalised_advantages(
            self.rewards, self.values, self.dones, last_values, self.gamma, self.lam
        )
        valid = self.valid
        self.returns.copy_(torch.where(valid, returns, self.values))
        a = advantages[valid]
        normalised = (advantages - a.mean()) / (a.std() + 1e-8) if a.numel() > 1 else advantages * 0.0
        self.advantages.copy_(torch.where(valid, normalised, 0.0))

    def surrogate(self, t: int, actions: torch.Tensor, mean: torch.Tensor) -> torch.Tensor:
        """[] L_clip of step t's stored actions [B, A] under the student's mean now [B, A] (with its graph)."""
        log_prob = gaussian_log_prob(torch.nan_to_num(actions, 0.0, 0.0, 0.0), mean, self.stds[t])
        return clipped_surrogate(log_prob, self.log_probs[t], self.advantages[t], self.clip)

    def update_critic(self, observations: TensorDict) -> float:
        """One gradient step of the critic on the rollout's states [T, B]; returns the value loss."""
        values = self.critic(observations.flatten(0, 1)).view(self.values.shape)
        loss = (values - self.returns).square()[self.valid].mean()
        self.optimizer.zero_grad()
        loss.backward()
        if self.max_grad_norm:
            nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
        self.optimizer.step()
        self.step = 0
        return float(loss.item())
