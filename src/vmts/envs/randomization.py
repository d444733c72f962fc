"""Domain randomization: sampling per-env physical parameters (paper Table "Domain Randomization")."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from vmts.envs.config import RandomizationCfg


@dataclass
class PhysicsParams:
    """Per-env physical parameters, [K] or [K, 3] tensors."""

    payload_kg: torch.Tensor
    com_shift_m: torch.Tensor
    friction: torch.Tensor
    """[K] contact friction coefficient, as the engine applies it (``RandomizationCfg.friction_combine``)."""
    kp_factor: torch.Tensor
    kd_factor: torch.Tensor
    delay_substeps: torch.Tensor
    """[K] int, actuation latency in physics substeps."""
    explicit_pd: torch.Tensor
    """[K] bool, the robots whose PD law is evaluated explicitly (``RandomizationCfg.explicit_pd_prob``)."""

    def as_observation(self) -> torch.Tensor:
        """[K, 8] privileged encoding: payload, CoM shift (3), friction, Kp, Kd factors, delay.

        The actuator model is left out: teachers were trained with this layout.
        """
        return torch.cat(
            [
                self.payload_kg[:, None],
                self.com_shift_m * 10.0,
                self.friction[:, None],
                self.kp_factor[:, None],
                self.kd_factor[:, None],
                self.delay_substeps[:, None].float(),
            ],
            dim=1,
        )


def _uniform(rng: tuple[float, float], k: int, g: torch.Generator, device: torch.device) -> torch.Tensor:
    return rng[0] + torch.rand(k, generator=g, device=device) * (rng[1] - rng[0])


def contact_friction(cfg: RandomizationCfg, drawn: torch.Tensor) -> torch.Tensor:
    """[K] the contact friction of robots whose drawn coefficients are ``drawn`` [K].

    "sampled": the drawn value itself; "average": its mean with ``cfg.ground_friction``, as PhysX
    combines two materials by default (see ``RandomizationCfg.friction_combine``).
    """
    if cfg.friction_combine == "average":
        return 0.5 * (drawn + cfg.ground_friction)
    return drawn


def sample_physics(
    cfg: RandomizationCfg, k: int, sim_dt_s: float, g: torch.Generator, device: torch.device
) -> PhysicsParams:
    """Draw K parameter sets; with randomization disabled, the nominal ones.

    The actuator model is drawn last, and only when ``explicit_pd_prob`` > 0, so that runs without it
    draw the same parameters as before it existed.
    """
    if not cfg.enabled:
        ones, zeros = torch.ones(k, device=device), torch.zeros(k, device=device)
        return PhysicsParams(
            zeros,
            torch.zeros(k, 3, device=device),
            ones.clone(),
            ones.clone(),
            ones.clone(),
            zeros.long(),
            zeros.bool(),
        )
    com = torch.stack([_uniform(r, k, g, device) for r in cfg.com_shift_m], dim=1)
    delay_s = _uniform(cfg.step_delay_s, k, g, device)
    params = PhysicsParams(
        payload_kg=_uniform(cfg.payload_mass_kg, k, g, device),
        com_shift_m=com,
        friction=contact_friction(cfg, _uniform(cfg.friction, k, g, device)),
        kp_factor=_uniform(cfg.kp_factor, k, g, device),
        kd_factor=_uniform(cfg.kd_factor, k, g, device),
        delay_substeps=torch.round(delay_s / sim_dt_s).long(),
        explicit_pd=torch.zeros(k, dtype=torch.bool, device=device),
    )
    if cfg.explicit_pd_prob > 0:
        params.explicit_pd = torch.rand(k, generator=g, device=device) < cfg.explicit_pd_prob
    return params
