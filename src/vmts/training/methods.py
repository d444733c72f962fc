"""The method registry: what each of the paper's methods trains, by name.

A method fixes the observation groups its actor reads, the actor's model class and the learning
algorithm; the critic is the same for every method (the clean privileged state ``critic``:
o_t + o_p + m_t, see ``vmts.envs.observations.default_groups``), so methods differ only where the
paper's methods differ. ``vmts train --method NAME`` picks one; the checkpoint records it, and
``eval``, ``play`` and ``depth`` rebuild the model from the checkpoint alone.

| method | paper | actor input | actor |
|---|---|---|---|
| ``blind`` | Blind | o_t | MLP |
| ``ts_teacher`` | teacher of TS and "w/o MoE" | o_t, o_p, m_t | MLP encoder of (o_p, m_t) + head |
| ``vmts_teacher`` | teacher of VMTS (Ours) | o_t, o_p, m_t, t_p | terrain-gated MoE of s_t + head |
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from vmts.policies.teachers import MoETeacher, TSTeacher

if TYPE_CHECKING:
    from vmts.training.config import TrainCfg


@dataclass(frozen=True)
class Method:
    """One trainable method."""

    name: str
    """Registry key (``--method``)."""
    summary: str
    """One line for ``--help`` and logs."""
    actor_groups: tuple[str, ...]
    """Observation groups of the actor, in order."""
    actor_class: type | str
    """rsl_rl model class of the actor (``MLPModel`` or a ``vmts.policies`` subclass)."""
    algorithm: str = "PPO"
    """Learning algorithm (``vmts.algorithms.ALGORITHMS``)."""
    critic_groups: tuple[str, ...] = ("critic",)
    """Observation groups of the critic."""

    def actor_cfg(self, cfg: TrainCfg) -> dict:
        """The actor's rsl_rl config block for a training config."""
        block = {
            "class_name": self.actor_class,
            "hidden_dims": list(cfg.actor_hidden_dims),
            "activation": "elu",
            "obs_normalization": cfg.obs_normalization,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": cfg.init_noise_std},
        }
        t = cfg.teacher
        if self.actor_class is TSTeacher:
            block.update(encoding_dim=t.encoding_dim, encoder_hidden_dims=list(t.encoder_hidden_dims))
        elif self.actor_class is MoETeacher:
            block.update(
                encoding_dim=t.encoding_dim,
                num_experts=t.num_experts,
                expert_hidden_dims=list(t.expert_hidden_dims),
                gate_hidden_dims=list(t.gate_hidden_dims),
                gate_dim=t.gate_dim,
                num_heads=t.num_heads,
                load_balance_coef=t.load_balance_coef,
            )
        return block


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("blind", "Blind: PPO, proprioception-only actor, privileged critic", ("policy",), "MLPModel"),
        Method(
            "ts_teacher",
            "TS teacher: PPO, MLP encoder of privileged physics + height map, action head on [o_t, z_T]",
            ("policy", "privileged", "height_map"),
            TSTeacher,
        ),
        Method(
            "vmts_teacher",
            "VMTS teacher: PPO, terrain-gated mixture of 4 experts, action head on [o_t, z_T]",
            ("policy", "privileged", "height_map", "terrain_type"),
            MoETeacher,
        ),
    )
}
"""Every method by name."""


def get_method(name: str) -> Method:
    """The method called ``name``.

    Raises:
        ValueError: no such method.
    """
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; expected one of {sorted(METHODS)}")
    return METHODS[name]


def rsl_rl_cfg(cfg: TrainCfg) -> dict:
    """The dict rsl_rl's ``construct_algorithm`` expects, for the config's method."""
    method = get_method(cfg.method)
    return {
        "algorithm": {"class_name": method.algorithm, **vars(cfg.ppo)},
        "actor": method.actor_cfg(cfg),
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(cfg.critic_hidden_dims),
            "activation": "elu",
            "obs_normalization": cfg.obs_normalization,
        },
        "obs_groups": {"actor": list(method.actor_groups), "critic": list(method.critic_groups)},
        "num_steps_per_env": cfg.num_steps_per_env,
        "multi_gpu": None,
    }
