"""The terrain curriculum rule of Rudin et al. (2022), measured along the commanded path.

legged_gym promotes a robot that walked more than half a tile from its spawn and demotes one whose
straight-line distance from the spawn is below half the commanded distance. With a yaw-rate
command a perfect tracker walks an arc, whose chord can be far below its path length, so that rule
demotes robots for tracking well; and a robot that overshoots its command (or drifts without one)
walks off the tile's centre and is promoted for tracking badly. Here both tests use the progress
*credited along the commanded direction* (:func:`credited_progress`, summed over the episode): each
policy step credits the displacement projected on the commanded direction, capped at the commanded
|v_cmd| dt, so walking faster than asked, sideways, or without a command earns nothing.

- promotion: legged_gym's test (ended more than half a tile from the spawn, i.e. left the easy
  centre of its tile) *and* a credited progress above half a tile (``TerrainCfg.promote_distance_m``
  sets another distance for both tests);
- demotion: credited progress below half the commanded distance (and not promoted).

A robot that tracks its command exactly has credited progress = commanded distance >= its distance
from the spawn (an arc is longer than its chord), so it is never demoted and is promoted exactly
when legged_gym would promote it; one that falls, stalls or only overshoots is not.
"""

from __future__ import annotations

import torch


def command_progress(delta_xy_w: torch.Tensor, yaw: torch.Tensor, command_xy_b: torch.Tensor) -> torch.Tensor:
    """[N] progress (m) of one step along the commanded direction.

    Args:
        delta_xy_w: [N, 2] world-frame displacement of the base over the step (m).
        yaw: [N] base yaw (rad) during the step.
        command_xy_b: [N, 2] commanded (v_x, v_y) in the yaw frame (m/s).

    Returns:
        The displacement projected on the unit commanded direction in the world frame (0 where
        the command is zero). An ideal tracker makes |v_cmd| dt per step.
    """
    c, s = torch.cos(yaw), torch.sin(yaw)
    dir_w = torch.stack(
        [c * command_xy_b[:, 0] - s * command_xy_b[:, 1], s * command_xy_b[:, 0] + c * command_xy_b[:, 1]], 1
    )
    norm = torch.linalg.norm(dir_w, dim=1)
    along = torch.sum(delta_xy_w * dir_w, dim=1) / torch.clamp(norm, min=1e-9)
    return torch.where(norm > 1e-9, along, torch.zeros_like(along))


def credited_progress(
    delta_xy_w: torch.Tensor, yaw: torch.Tensor, command_xy_b: torch.Tensor, dt_s: float
) -> torch.Tensor:
    """[N] curriculum credit (m) of one step: :func:`command_progress` capped at |v_cmd| dt.

    Args:
        delta_xy_w: [N, 2] world-frame displacement of the base over the step (m).
        yaw: [N] base yaw (rad) during the step.
        command_xy_b: [N, 2] commanded (v_x, v_y) in the yaw frame (m/s).
        dt_s: Policy step (s).

    Returns:
        min(progress along the command, |v_cmd| dt): overshoot is not credited, going backwards
        is (negatively); 0 where the command is zero.
    """
    cap = torch.linalg.norm(command_xy_b, dim=1) * dt_s
    return torch.minimum(command_progress(delta_xy_w, yaw, command_xy_b), cap)


def update_levels(
    levels: torch.Tensor,
    distance_m: torch.Tensor,
    progress_m: torch.Tensor,
    command_distance_m: torch.Tensor,
    tile_size_m: float,
    num_levels: int,
    generator: torch.Generator | None = None,
    promote_distance_m: float | None = None,
) -> torch.Tensor:
    """New levels of robots at reset.

    Promote a robot that ended more than half a tile (or ``promote_distance_m``) from its spawn
    *and* was credited more than that along its commands; demote one whose credited progress is
    below half its commanded distance (and was not promoted). Robots that solve the top level are
    sent to a random level; levels never go below 0.

    Args:
        levels: [K] current levels.
        distance_m: [K] straight-line distance from the spawn point at the end of the episode.
        progress_m: [K] credited progress along the commands (:func:`credited_progress`),
            summed over the episode.
        command_distance_m: [K] the distance the commands asked for over a whole episode
            (|v_cmd_xy| integrated over the time lived, plus the current |v_cmd_xy| over the time
            left, so a robot that falls early is measured against the full episode).
        tile_size_m: Tile side.
        num_levels: Number of levels.
        generator: RNG of the random level of top-level robots.
        promote_distance_m: Promotion distance (m); None = half a tile (legged_gym).

    """
    far = 0.5 * tile_size_m if promote_distance_m is None else promote_distance_m
    up = (distance_m > far) & (progress_m > far)
    down = (progress_m < 0.5 * command_distance_m) & ~up
    new = levels + up.long() - down.long()
    solved = new >= num_levels
    if solved.any():
        random = torch.randint(0, num_levels, new.shape, generator=generator, device=new.device)
        new = torch.where(solved, random, new)
    return torch.clamp(new, min=0)
