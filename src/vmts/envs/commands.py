"""Velocity command sampling."""

from __future__ import annotations

import torch

from vmts.envs.config import CommandsCfg


def sample_commands(cfg: CommandsCfg, n: int, generator: torch.Generator, device: torch.device | str) -> torch.Tensor:
    """[n, 3] commands (v_x m/s, v_y m/s, yaw rate rad/s), uniform in the configured ranges."""
    low = torch.tensor([cfg.lin_vel_x[0], cfg.lin_vel_y[0], cfg.ang_vel_yaw[0]], device=device)
    high = torch.tensor([cfg.lin_vel_x[1], cfg.lin_vel_y[1], cfg.ang_vel_yaw[1]], device=device)
    u = torch.rand((n, 3), generator=generator, device=device)
    return low + u * (high - low)
