"""The env's weighted sum of reward terms, and each term's running sum over the episode."""

from __future__ import annotations

import torch

from vmts.envs.config import RewardsCfg
from vmts.envs.rewards import REWARD_TERMS, RewardInputs


class RewardSum:
    """The configured terms of ``REWARD_TERMS``, each x its weight (x dt with ``scale_by_dt``), summed.

    Args:
        cfg: Weights and parameters of the terms.
        dt: Policy step (s).
        num_envs: N.
        device: Device of the sums.
    """

    def __init__(self, cfg: RewardsCfg, dt: float, num_envs: int, device: torch.device) -> None:
        self.cfg = cfg
        self.weights = cfg.resolved_weights()
        """{term: weight} of every term in use."""
        self.scale = dt if cfg.scale_by_dt else 1.0
        self.names = tuple(self.weights)
        self._fns = [REWARD_TERMS[name] for name in self.names]
        self._coefs = torch.tensor([w * self.scale for w in self.weights.values()], device=device)  # [T]
        self.episode_sums = torch.zeros(len(self.names), num_envs, device=device)
        """[T, N] each term's weighted sum over the running episode, in ``names`` order."""

    def __call__(self, inputs: RewardInputs) -> torch.Tensor:
        """[N] the step's reward: every term x its weight x dt, summed (terms in ``names`` order)."""
        values = torch.stack([fn(inputs, self.cfg.params) for fn in self._fns]) * self._coefs[:, None]  # [T, N]
        self.episode_sums += values
        total = values[0].clone()
        for v in values[1:]:  # term by term, in order: the same float sums as adding each term as it comes
            total += v
        if self.cfg.only_positive:
            total = torch.clamp(total, min=0.0)
        return total
