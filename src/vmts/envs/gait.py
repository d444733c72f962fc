"""The gait clock: phase, its observation and the paper's reference contact pattern."""

from __future__ import annotations

import math

import torch


def gait_phase(episode_time_s: torch.Tensor, period_s: float) -> torch.Tensor:
    """[N] phase t / T in [0, 1) of the gait clock, restarted at every reset."""
    return torch.remainder(episode_time_s / period_s, 1.0)


def phase_observation(phase: torch.Tensor) -> torch.Tensor:
    """[N, 2] (sin 2 pi phase, cos 2 pi phase): the 2-dim reference-phase input p_t."""
    angle = 2.0 * math.pi * phase
    return torch.stack([torch.sin(angle), torch.cos(angle)], dim=1)


def gait_reference(phase: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The paper's reference contact C_i and swing-height shape for both feet.

    Args:
        phase: [N] gait phase t / T in [0, 1).

    Returns:
        stance: [N, 2] bool, C_i (True = stance): C_i = stance iff sin(2 pi t / T + theta_i) < 0,
            theta = 0 (left), pi (right), so the left foot swings in the first half period.
        swing_shape: [N, 2] in [0, 1]: 0.5 (1 - cos(4 pi t / T)) during swing, 0 in stance;
            the paper's h_target = h_max x swing_shape rises to h_max at mid-swing.

    """
    angle = 2.0 * math.pi * phase
    s = torch.stack([torch.sin(angle), torch.sin(angle + math.pi)], dim=1)
    stance = s < 0.0
    shape = 0.5 * (1.0 - torch.cos(2.0 * angle)).unsqueeze(1).expand(-1, 2)
    return stance, torch.where(stance, torch.zeros_like(shape), shape)
