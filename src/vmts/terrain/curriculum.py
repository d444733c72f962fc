"""The terrain curriculum rule: promote the robots that walked out of their tile's easy centre as told.

legged_gym (Rudin et al. 2022) and Isaac Lab promote a robot that ended more than half a tile from its
spawn and demote one whose straight-line distance from the spawn is below half the commanded
distance. With this project's commands (the paper's ranges: at most 0.5 m/s forward, re-aimed every
10 s, heading commands) a robot that tracks every command perfectly ends past half an 8 m tile in
only 36% of its episodes (``analysis/curriculum_rule.py``), so the curriculum holds competent
walkers on easy rows; and with a yaw-rate command a perfect tracker walks an arc whose chord is
far below its path length, so the straight-line test demotes robots for tracking well.

Here the tests read the progress *credited along the commanded direction* (:func:`credited_progress`,
summed over the episode: each policy step credits the displacement projected on the commanded
direction, capped at the commanded |v_cmd| dt, so walking faster than asked, sideways, or without a
command earns nothing), and promotion is scaled by what the commands asked for:

- promotion: the robot lived its whole episode (no fall), ended out of the tile's easy centre
  (farther than ``TerrainCfg.promote_threshold_m`` from its spawn: by default twice the flat
  platform's half-width, 2 m, which on stairs is past the first steps in every direction), was
  credited at least that far, and was credited at least ``promote_tracking`` (one half) of the
  distance its commands asked for;
- demotion: credited progress below half the commanded distance (and not promoted), as legged_gym.

So a robot that tracks exactly is never demoted (its credit is the commanded distance) and is
promoted in every episode whose commands carry it out of the centre (79% of the sampler's episodes);
one that falls, stalls, drifts without a command or walks under half of its commands is not.

Why one half: it is the field's own line between walking and failing (legged_gym and Isaac Lab
demote below half the commanded distance), so a robot that lived and left the centre is either
promoted or demoted, never held. A stricter share holds competent walkers back: on the plane's
level 0, two committed VMTS teachers (778 and 1600 iterations; paper-protocol velocity errors
0.19 m/s) are credited a median 0.68-0.69 and 0.73-0.75 of their asked distance, and would be
promoted in 12-17% and 29-40% of their episodes at 3/4, in 60-63% and 65-67% at 1/2
(``analysis/curriculum_policy.py``, ``results/teachers/curriculum_policy/``).
"""

from __future__ import annotations

import torch

from vmts.terrain.config import INIT_LEVELS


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
    survived: torch.Tensor,
    num_levels: int,
    promote_distance_m: float,
    promote_tracking: float,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """New levels of robots at reset (the rule of this module's docstring).

    Robots that solve the top level are sent to a random level; levels never go below 0.

    Args:
        levels: [K] current levels.
        distance_m: [K] straight-line distance from the spawn point at the end of the episode.
        progress_m: [K] credited progress along the commands (:func:`credited_progress`),
            summed over the episode.
        command_distance_m: [K] the distance the commands asked for over a whole episode
            (|v_cmd_xy| integrated over the time lived, plus the current |v_cmd_xy| over the time
            left, so a robot that falls early is measured against the full episode).
        survived: [K] the episode ended by its time limit (not by a fall or a bad state).
        num_levels: Number of levels.
        promote_distance_m: Distance from the spawn, and credit, a promotion needs (m).
        promote_tracking: Share of the commanded distance a promotion must be credited.
        generator: RNG of the random level of top-level robots.

    """
    up = (
        survived
        & (distance_m > promote_distance_m)
        & (progress_m > promote_distance_m)
        & (progress_m >= promote_tracking * command_distance_m)
    )
    down = (progress_m < 0.5 * command_distance_m) & ~up
    new = levels + up.long() - down.long()
    solved = new >= num_levels
    if solved.any():
        random = torch.randint(0, num_levels, new.shape, generator=generator, device=new.device)
        new = torch.where(solved, random, new)
    return torch.clamp(new, min=0)


def initial_levels(types: torch.Tensor, top: int, how: str, generator: torch.Generator, num_types: int) -> torch.Tensor:
    """[N] the robots' first rows, each in 0 .. ``top``.

    - ``random``: each robot's row drawn uniformly and independently (legged_gym);
    - ``even``: the robots of each terrain type dealt out over the rows in turn, in env order, from
      a row drawn per type: a type's rows then hold counts that differ by at most one. A run whose
      robots stay on their rows (no curriculum) trains on every row alike; drawn at random, 26
      robots of a type over 10 rows leave some rows empty and others with five or six.

    Args:
        types: [N] terrain type index of each robot's column (env order).
        top: the highest initial row (``TerrainCfg.init_level_cap``).
        how: one of ``INIT_LEVELS``.
        generator: the draws (rows, or each type's first row).
        num_types: types the offsets are drawn for (every index of ``types`` is below it).

    Raises:
        ValueError: ``how`` is not one of ``INIT_LEVELS``.
    """
    rows = top + 1
    if how == "random":
        return torch.randint(0, rows, types.shape, generator=generator, device=types.device)
    if how != "even":
        raise ValueError(f"init_levels must be one of {INIT_LEVELS}, got {how!r}")
    offsets = torch.randint(0, rows, (num_types,), generator=generator, device=types.device)
    one_hot = torch.nn.functional.one_hot(types, num_types)
    rank = (one_hot.cumsum(0) * one_hot).sum(1) - 1  # the robot's index among its type's robots
    return (rank + offsets[types]) % rows
