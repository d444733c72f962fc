"""The terrain curriculum rule of Rudin et al. (2022), as a pure function."""

from __future__ import annotations

import torch


def update_levels(
    levels: torch.Tensor,
    distance_m: torch.Tensor,
    command_distance_m: torch.Tensor,
    tile_size_m: float,
    num_levels: int,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """New levels of robots at reset.

    Promote a robot that walked more than half a tile from its spawn; demote one that walked less
    than half its commanded distance (and was not promoted). Robots that solve the top level are
    sent to a random level; levels never go below 0.

    Args:
        levels: [K] current levels.
        distance_m: [K] distance walked from the spawn point this episode.
        command_distance_m: [K] |v_cmd_xy| x episode length: the distance the command asked for.
        tile_size_m: Tile side.
        num_levels: Number of levels.
        generator: RNG for the random level of top-level robots.

    """
    up = distance_m > 0.5 * tile_size_m
    down = (distance_m < 0.5 * command_distance_m) & ~up
    new = levels + up.long() - down.long()
    solved = new >= num_levels
    if solved.any():
        random = torch.randint(0, num_levels, new.shape, generator=generator, device=new.device)
        new = torch.where(solved, random, new)
    return torch.clamp(new, min=0)
