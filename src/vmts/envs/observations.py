"""Observation terms and groups; every size is derived from the terms, never kept by hand.

A group is an ordered list of :class:`ObsTerm`. The env evaluates each term to a [N, k] tensor,
scales it, adds noise where the group is noisy, and concatenates. ``group_layout`` reports the
(name, size) list that the policy export and the tests read.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from vmts.errors import ConfigError
from vmts.terrain.categories import terrain_category

if TYPE_CHECKING:
    from vmts.envs.locomotion import LocomotionEnv


@dataclass(frozen=True)
class ObsTerm:
    """One named observation quantity."""

    name: str
    """Name used in logs and exports."""
    fn: Callable[[LocomotionEnv], torch.Tensor]
    """env -> [N, k], already scaled."""
    noise: Callable[[LocomotionEnv], float] | None = None
    """Half-width of the uniform noise in the scaled units, or None."""


def _ang_vel(env: LocomotionEnv) -> torch.Tensor:
    return env.base_ang_vel_b * env.cfg.obs_scales.ang_vel


def _gravity(env: LocomotionEnv) -> torch.Tensor:
    return env.projected_gravity_b


def _joint_pos(env: LocomotionEnv) -> torch.Tensor:
    return (env.joint_pos - env.default_joint_pos) * env.cfg.obs_scales.joint_pos


def _joint_vel(env: LocomotionEnv) -> torch.Tensor:
    return env.joint_vel * env.cfg.obs_scales.joint_vel


def _last_action(env: LocomotionEnv) -> torch.Tensor:
    return env.actions


def _commands(env: LocomotionEnv) -> torch.Tensor:
    return env.commands * env.commands_scale


def _gait_phase(env: LocomotionEnv) -> torch.Tensor:
    return env.phase_obs


def _lin_vel(env: LocomotionEnv) -> torch.Tensor:
    return env.base_lin_vel_b * env.cfg.obs_scales.lin_vel


def _physics_params(env: LocomotionEnv) -> torch.Tensor:
    return env.privileged_params


def _foot_contact(env: LocomotionEnv) -> torch.Tensor:
    return env.feet.contact.float()


def _foot_clearance(env: LocomotionEnv) -> torch.Tensor:
    return env.feet.clearance_m * FOOT_CLEARANCE_SCALE


FOOT_CLEARANCE_SCALE = 10.0
"""Foot clearance in the estimator targets, per metre (1 = 10 cm, the order of a swing's height)."""


def _height_map(env: LocomotionEnv) -> torch.Tensor:
    return env.height_map_obs


def _height_map_clean(env: LocomotionEnv) -> torch.Tensor:
    return env.height_map_clean


def _terrain_type(env: LocomotionEnv) -> torch.Tensor:
    return terrain_category(env.terrain.terrain_type(), env.cfg.terrain_categories)


PROPRIOCEPTION: tuple[ObsTerm, ...] = (
    ObsTerm("base_ang_vel", _ang_vel, lambda e: e.cfg.noise.ang_vel * e.cfg.obs_scales.ang_vel),
    ObsTerm("projected_gravity", _gravity, lambda e: e.cfg.noise.gravity),
    ObsTerm("joint_pos", _joint_pos, lambda e: e.cfg.noise.joint_pos * e.cfg.obs_scales.joint_pos),
    ObsTerm("joint_vel", _joint_vel, lambda e: e.cfg.noise.joint_vel * e.cfg.obs_scales.joint_vel),
    ObsTerm("last_action", _last_action),
    ObsTerm("commands", _commands),
    ObsTerm("gait_phase", _gait_phase),
)
"""o_t of the paper: 3 + 3 + 6 + 6 + 6 + 3 + 2 = 29 dims."""

PRIVILEGED: tuple[ObsTerm, ...] = (
    ObsTerm("base_lin_vel", _lin_vel),
    ObsTerm("physics_params", _physics_params),
    ObsTerm("foot_contact", _foot_contact),
)
"""o_p: true base velocity, randomized physics (payload, CoM shift, friction, Kp/Kd factors,
actuation delay) and foot contacts, seen by the critic (and later the teacher) only."""


@dataclass(frozen=True)
class ObsGroup:
    """An ordered set of terms, noisy or clean."""

    terms: tuple[ObsTerm, ...]
    noisy: bool


HEIGHT_MAP = ObsTerm("height_map", _height_map)
"""m_t: the privileged height map around the base (terrain only), as the teacher's actor reads it:
with ``HeightMapCfg``'s noise and grid shift when they are set."""

HEIGHT_MAP_CLEAN = ObsTerm("height_map", _height_map_clean)
"""m_t on the true grid without noise: the critic's (identical to ``HEIGHT_MAP`` by default)."""

ESTIMATOR_TARGETS: tuple[ObsTerm, ...] = (
    ObsTerm("base_lin_vel", _lin_vel),
    ObsTerm("foot_clearance", _foot_clearance),
)
"""What PIE's explicit estimator regresses (the simulator's truth): base velocity (scaled as o_p's)
and the height of each foot above the ground under it (x ``FOOT_CLEARANCE_SCALE``)."""

TERRAIN_TYPE = ObsTerm("terrain_type", _terrain_type)
"""t_p: one-hot terrain category of the env's tile, the gate input of the teacher's experts."""


def default_groups(categories: str = "types") -> dict[str, ObsGroup]:
    """The observation groups every method picks from (``vmts.training.methods``).

    - ``policy``: o_t, noisy: what the robot itself measures (29);
    - ``privileged``: o_p, clean (3 + 8 + 2 = 13);
    - ``height_map``: m_t (11 x 11 = 121; constant on flat ground), clean unless ``HeightMapCfg``
      sets its noise or grid shift;
    - ``terrain_type``: t_p, one-hot (7, or 4 with ``categories="paper"``);
    - ``critic``: o_t + o_p + m_t, clean (m_t on the true grid): the value function's s_t, the same
      for every method;
    - ``estimator_targets``: base velocity and foot clearances, clean (3 + 2): PIE's regression targets.
    """
    privileged = PRIVILEGED + (HEIGHT_MAP_CLEAN,)
    return {
        "policy": ObsGroup(PROPRIOCEPTION, noisy=True),
        "privileged": ObsGroup(PRIVILEGED, noisy=False),
        "height_map": ObsGroup((HEIGHT_MAP,), noisy=False),
        "critic": ObsGroup(PROPRIOCEPTION + privileged, noisy=False),
        "terrain_type": ObsGroup((TERRAIN_TYPE,), noisy=False),
        "estimator_targets": ObsGroup(ESTIMATOR_TARGETS, noisy=False),
    }


def compute_group(env: LocomotionEnv, group: ObsGroup, generator: torch.Generator) -> torch.Tensor:
    """Evaluate a group to [N, D]."""
    parts = []
    for term in group.terms:
        x = term.fn(env)
        if group.noisy and env.cfg.noise.enabled and term.noise is not None:
            u = torch.rand(x.shape, generator=generator, device=x.device) * 2.0 - 1.0
            x = x + u * term.noise(env)
        parts.append(x)
    return torch.cat(parts, dim=1)


def group_layout(env: LocomotionEnv, group: ObsGroup) -> list[tuple[str, int]]:
    """(term name, size) of each term of a group, in order, measured on the env."""
    return [(t.name, int(t.fn(env).shape[1])) for t in group.terms]


def observed_and_computed(
    groups: tuple[str, ...], camera: bool, requested: Sequence[str] | None
) -> tuple[tuple[str, ...], list[str]]:
    """The groups an env hands over, and those of ``groups`` it computes for them.

    Args:
        groups: The env's groups (``default_groups``); with a ``camera`` also ``depth`` and
            ``proprio_history``, whose history needs ``policy`` computed.
        requested: The groups its user reads; None: every one.

    Raises:
        ConfigError: ``requested`` names a group the env does not have.
    """
    camera_groups = ("depth", "proprio_history") if camera else ()
    available = (*groups, *camera_groups)
    observed = available if requested is None else tuple(dict.fromkeys(requested))
    unknown = [g for g in observed if g not in available]
    if unknown:
        raise ConfigError(f"observed_groups {unknown} are not observation groups of this env; expected {available}")
    return observed, [g for g in groups if g in observed or (g == "policy" and camera_groups)]
