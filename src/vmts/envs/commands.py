"""Velocity commands: uniform sampling and legged_gym's heading commands.

With ``heading_command`` (the default, as legged_gym's rough-terrain tasks), a command is a body
velocity (v_x, v_y) and a world heading; the yaw-rate command is a proportional controller on the
heading error, clipped to the paper's yaw range. A robot that tracks its command then walks a
nearly straight line once it faces its heading, instead of the circle of radius |v| / w_z that a
constant yaw rate draws, so the terrain curriculum sees the distance it walks (see
``vmts.terrain.curriculum``).
"""

from __future__ import annotations

import math

import torch

from vmts.envs.config import CommandsCfg


def _uniform(rng: tuple[float, float], n: int, g: torch.Generator, device: torch.device | str) -> torch.Tensor:
    return rng[0] + torch.rand(n, generator=g, device=device) * (rng[1] - rng[0])


def sample_commands(
    cfg: CommandsCfg, n: int, generator: torch.Generator, device: torch.device | str
) -> tuple[torch.Tensor, torch.Tensor]:
    """Draw n commands.

    Returns:
        commands: [n, 3] (v_x m/s, v_y m/s, yaw rate rad/s), uniform in the configured ranges (with
            heading commands, the yaw rate is overwritten every step by :func:`heading_yaw_rate`).
        heading: [n] world heading (rad), uniform in ``cfg.heading_rad``.
    """
    vx = _uniform(cfg.lin_vel_x, n, generator, device)
    vy = _uniform(cfg.lin_vel_y, n, generator, device)
    wz = _uniform(cfg.ang_vel_yaw, n, generator, device)
    heading = _uniform(cfg.heading_rad, n, generator, device)
    return torch.stack([vx, vy, wz], dim=1), heading


def wrap_to_pi(angle: torch.Tensor) -> torch.Tensor:
    """Angles (rad) wrapped into [-pi, pi)."""
    return torch.remainder(angle + math.pi, 2.0 * math.pi) - math.pi


def heading_yaw_rate(cfg: CommandsCfg, heading: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """[N] yaw-rate command clip(k * wrap(heading - yaw), yaw range), k = ``cfg.heading_stiffness`` (1/s)."""
    rate = cfg.heading_stiffness * wrap_to_pi(heading - yaw)
    return torch.clamp(rate, cfg.ang_vel_yaw[0], cfg.ang_vel_yaw[1])
