"""Quaternion helpers (w, x, y, z convention, as MuJoCo), batched over the leading dims."""

from __future__ import annotations

import torch


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate [..., 3] vectors by [..., 4] unit quaternions (body -> world)."""
    w, xyz = q[..., :1], q[..., 1:]
    t = 2.0 * torch.cross(xyz, v, dim=-1)
    return v + w * t + torch.cross(xyz, t, dim=-1)


def quat_rotate_inverse(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate [..., 3] world vectors into the frame of [..., 4] unit quaternions (world -> body)."""
    conj = torch.cat([q[..., :1], -q[..., 1:]], dim=-1)
    return quat_rotate(conj, v)


def yaw_quat(yaw_rad: torch.Tensor) -> torch.Tensor:
    """[N, 4] quaternions of pure yaw rotations."""
    half = 0.5 * yaw_rad
    zeros = torch.zeros_like(half)
    return torch.stack([torch.cos(half), zeros, zeros, torch.sin(half)], dim=-1)


def yaw_from_quat(q: torch.Tensor) -> torch.Tensor:
    """[...] yaw angle (rad) of [..., 4] quaternions."""
    w, x, y, z = q.unbind(-1)
    return torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
