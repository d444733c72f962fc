"""Where a robot starts: high enough that no foot begins inside the ground."""

from __future__ import annotations

import torch

from vmts.robots.p1 import FOOT_RADIUS_M
from vmts.sim import PhysicsBackend
from vmts.terrain import FlatTerrain, TileTerrain

_RING_ANGLES = torch.arange(16) * (2 * torch.pi / 16)
_FOOT_RING = torch.cat([torch.zeros(1, 2), torch.stack([torch.cos(_RING_ANGLES), torch.sin(_RING_ANGLES)], 1)])
"""[17, 2] the centre and 16 points of the unit circle: where the ground under a foot is sampled at spawn."""


def spawn_lift(
    sim: PhysicsBackend,
    terrain: FlatTerrain | TileTerrain,
    ids: torch.Tensor,
    qpos: torch.Tensor,
    foot_sites: list[int],
    clearance_m: float,
) -> torch.Tensor:
    """[K] height (m) to raise spawning robots ``ids`` (poses [K, 13] ``qpos``) by.

    The feet are placed by forward kinematics of the sampled pose. A foot sphere is clear of the
    ground when its lowest point is above the highest ground within its radius (on a slope the
    sphere touches beside the point under its centre), so the ground is sampled at the centre
    and on the circle of the foot's radius, and a foot below it lifts its robot by the
    difference plus ``clearance_m``.
    """
    feet = sim.site_positions(ids, qpos, foot_sites)  # [K, 2, 3]
    ring = _FOOT_RING.to(feet.device) * FOOT_RADIUS_M  # [R, 2]
    pts = feet[:, :, None, :2] + ring  # [K, 2, R, 2]
    ground = terrain.height(pts.reshape(len(ids), -1, 2), ids).reshape(pts.shape[:-1]).max(dim=2).values
    depth = ground + FOOT_RADIUS_M + clearance_m - feet[:, :, 2]
    return torch.clamp(depth.max(dim=1).values, min=0.0)
