"""Why an episode ends early, and the base height over the ground (terminations, rewards, evaluation)."""

from __future__ import annotations

import torch

from vmts.envs.config import TerminationCfg
from vmts.robots.p1 import COLLISION_SENSORS, TERMINATION_CONTACT_SENSORS

TERMINATION_CAUSES: tuple[str, ...] = ("base_contact", "abad_contact", "tilt", "low_base")
"""Why an episode ends early (``extras["termination_causes"]``); a fall may have several at once."""
_TERMINATION_LINKS = [COLLISION_SENSORS.index(n) for n in TERMINATION_CONTACT_SENSORS]


def base_height_over_ground(base_z_m: torch.Tensor, ground_m: torch.Tensor) -> torch.Tensor:
    """[N] base height (m) over the ground under the robot: base z minus the mean of the height scan.

    As legged_gym measures it: the mean of the ground under the height-map grid (11 x 11 points over
    +-0.5 m by default) moves smoothly as the robot crosses a stair edge, where the ground at the single
    point under the base jumps by a whole riser. Used by the reward, the terminations and the
    evaluation's height error alike.

    Args:
        base_z_m: [N] base heights (world, m).
        ground_m: [N, P] ground heights under the grid points (m).
    """
    return base_z_m - ground_m.mean(dim=1)


def termination_causes(
    cfg: TerminationCfg,
    link_contact_force: torch.Tensor,
    projected_gravity_b: torch.Tensor,
    base_height_m: torch.Tensor,
) -> dict[str, torch.Tensor]:
    """[N] bool per cause of ``TERMINATION_CAUSES``, of the state after a step's physics.

    Args:
        cfg: The thresholds.
        link_contact_force: [N, L] contact force (N) on each link of ``COLLISION_SENSORS``.
        projected_gravity_b: [N, 3] gravity direction in the base frame.
        base_height_m: [N] base height over the ground (:func:`base_height_over_ground`).
    """
    force = link_contact_force[:, _TERMINATION_LINKS]  # [N, 3]: base, abad L, abad R (N)
    return {
        "base_contact": force[:, 0] > cfg.contact_force_n,
        "abad_contact": (force[:, 1:] > cfg.contact_force_n).any(dim=1),
        "tilt": torch.acos(torch.clamp(-projected_gravity_b[:, 2], -1.0, 1.0)) > cfg.max_tilt_rad,
        # non-finite states never get here (the NaN guard in step)
        "low_base": base_height_m < cfg.min_base_height_m,
    }
