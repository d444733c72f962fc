"""The feet's contact state, air time and swing apex: a stateful term of the env, with ``reset(ids)``."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class FeetStep:
    """What one physics step's contact update gives the rewards (each [N, 2])."""

    contact: torch.Tensor
    """Foot force above the contact threshold now."""
    first_contact: torch.Tensor
    """Touch-down: airborne until now, in contact now or at the step before (filtered)."""
    air_time_s: torch.Tensor
    """Time in the air, up to and including this step (before a touch-down clears it)."""


class FeetTracker:
    """Per-foot contact, air time and swing apex of N robots (legged_gym's ``feet_air_time`` bookkeeping).

    A contact is filtered over two steps (contact now or at the last step), since a foot's contact
    force flickers as it lands; air time and the swing's highest clearance run while a foot is off
    the ground and are kept as ``last_*`` at its touch-down (the unbalance rewards compare them).

    Args:
        num_envs: N.
        device: Device of the state.
    """

    def __init__(self, num_envs: int, device: torch.device) -> None:
        z = lambda: torch.zeros(num_envs, 2, device=device)  # noqa: E731
        self.contact = torch.zeros(num_envs, 2, dtype=torch.bool, device=device)
        """[N, 2] unfiltered contact at the last step (the filter's other half at the next)."""
        self.clearance_m = z()
        """[N, 2] height (m) of each foot's sole above the ground under it, as of the last physics step."""
        self.air_time, self.swing_height = z(), z()
        """[N, 2] time in the air (s) and highest clearance (m) of the running swing."""
        self.last_air_time, self.last_swing_height = z(), z()
        """[N, 2] the same of the last finished swing."""

    def update(self, foot_force: torch.Tensor, foot_height_m: torch.Tensor, dt: float, threshold_n: float) -> FeetStep:
        """Advance by one policy step of ``dt`` s from [N, 2] foot forces (N) and sole heights (m)."""
        contact = foot_force > threshold_n
        contact_filt = contact | self.contact
        self.contact = contact
        self.clearance_m = foot_height_m
        first_contact = (self.air_time > 0.0) & contact_filt
        self.air_time += dt
        self.swing_height = torch.maximum(self.swing_height, foot_height_m)
        air_time = self.air_time.clone()
        self.last_air_time = torch.where(first_contact, air_time, self.last_air_time)
        self.last_swing_height = torch.where(first_contact, self.swing_height, self.last_swing_height)
        self.air_time = self.air_time * (~contact_filt)
        self.swing_height = self.swing_height * (~contact_filt)
        return FeetStep(contact, first_contact, air_time)

    def reset(self, ids: torch.Tensor) -> None:
        """Clear the state of robots ``ids`` (the clearance is refreshed by their next step)."""
        for buf in (self.air_time, self.swing_height, self.last_air_time, self.last_swing_height):
            buf[ids] = 0.0
        self.contact[ids] = False
