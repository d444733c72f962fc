"""Interval events of an episode (new commands, pushes) and the statistics logged when episodes end."""

from __future__ import annotations

import torch

from vmts.envs.config import RandomizationCfg


def due(steps: torch.Tensor, period_s: float, dt: float) -> torch.Tensor:
    """Ids of the envs whose episode step count [N] is a positive multiple of ``period_s`` (in steps of ``dt``)."""
    every = max(1, int(round(period_s / dt)))
    return ((steps % every == 0) & (steps > 0)).nonzero(as_tuple=False).flatten()


def push_velocities(cfg: RandomizationCfg, k: int, generator: torch.Generator, device: torch.device) -> torch.Tensor:
    """[K, 3] base velocity changes (m/s) of K pushes: U(-a, a) in x and y, none in z."""
    dv = torch.rand(k, 2, generator=generator, device=device) * 2 - 1
    return torch.cat([dv * cfg.push_vel_xy_m_s, torch.zeros(k, 1, device=device)], dim=1)


def episode_log(
    reward_names: tuple[str, ...],
    episode_sums: torch.Tensor,
    episode_length_s: float,
    walked_m: torch.Tensor,
    progress_m: torch.Tensor,
    length_steps: torch.Tensor,
    dt: float,
    causes: dict[str, torch.Tensor],
    time_outs: torch.Tensor,
) -> dict[str, torch.Tensor]:
    """The ``extras["log"]`` entries of K episodes ending now.

    Args:
        reward_names: The T reward terms.
        episode_sums: [T, K] each term's weighted sum over each episode (normalised here per second
            of a full episode, ``episode_length_s``, as legged_gym logs them).
        walked_m, progress_m: [K] distance from the spawn and credited progress (m).
        length_steps: [K] policy steps of each episode, of ``dt`` s.
        causes: Termination causes, each [K] bool; time_outs: [K] bool.
    """
    log: dict[str, torch.Tensor] = {}
    means = episode_sums.mean(dim=1) / episode_length_s  # [T]
    for name, mean in zip(reward_names, means, strict=True):
        log[f"Episode_Reward/{name}"] = mean
    log["Episode/distance_m"] = torch.mean(walked_m)
    log["Episode/progress_m"] = torch.mean(progress_m)
    log["Episode/length_s"] = torch.mean(length_steps.float()) * dt
    for cause, hit in causes.items():  # share of the episodes ended now
        log[f"Episode_Termination/{cause}"] = torch.mean(hit.float())
    log["Episode_Termination/time_out"] = torch.mean(time_outs.float())
    return log
