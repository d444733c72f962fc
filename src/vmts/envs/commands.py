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
from vmts.terrain.curriculum import credited_progress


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


def ideal_tracker_episodes(
    cfg: CommandsCfg,
    num: int,
    generator: torch.Generator,
    episode_s: float = 20.0,
    dt_s: float = 0.02,
    speed_factor: float = 1.0,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Whole episodes of robots that track the sampler's commands exactly, for the curriculum rule.

    Each robot starts at the origin with a uniform yaw, draws its commands as the env does (resampled
    every ``cfg.resampling_time_s``; with heading commands the yaw rate follows
    :func:`heading_yaw_rate` every step), and moves its base at ``speed_factor`` x the commanded body
    velocity and at the commanded yaw rate. No physics: this is what the rule of
    :mod:`vmts.terrain.curriculum` sees of a perfect (or uniformly slow, ``speed_factor`` < 1) policy.

    Args:
        cfg: Command sampler.
        num: Number of robots.
        generator: RNG of the yaws and commands.
        episode_s: Episode length (s).
        dt_s: Policy step (s).
        speed_factor: Walked speed per commanded speed.

    Returns:
        distance_m: [num] straight-line distance from the spawn at the end (m).
        progress_m: [num] credited progress along the commands, summed over the episode (m).
        asked_m: [num] commanded distance |v_cmd_xy| integrated over the episode (m).
    """
    steps, every = round(episode_s / dt_s), round(cfg.resampling_time_s / dt_s)
    xy = torch.zeros(num, 2)
    yaw = torch.rand(num, generator=generator) * 2 * math.pi - math.pi
    cmd, head = sample_commands(cfg, num, generator, "cpu")
    progress, asked = torch.zeros(num), torch.zeros(num)
    for t in range(steps):
        if t > 0 and t % every == 0:
            cmd, head = sample_commands(cfg, num, generator, "cpu")
        if cfg.heading_command:
            cmd[:, 2] = heading_yaw_rate(cfg, head, yaw)
        c, s = torch.cos(yaw), torch.sin(yaw)
        step = speed_factor * dt_s * torch.stack([c * cmd[:, 0] - s * cmd[:, 1], s * cmd[:, 0] + c * cmd[:, 1]], 1)
        progress += credited_progress(step, yaw, cmd[:, :2], dt_s)
        asked += torch.linalg.norm(cmd[:, :2], dim=1) * dt_s
        xy = xy + step
        yaw = wrap_to_pi(yaw + cmd[:, 2] * dt_s)
    return torch.linalg.norm(xy, dim=1), progress, asked
