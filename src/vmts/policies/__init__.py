"""Policy models (rsl_rl model interface): the privileged teachers, the depth student and PIE's actor.

Every model subclasses rsl_rl's ``MLPModel`` and is built by ``class_name`` from the method
registry (``vmts.training.methods``), so rsl_rl's PPO and Distillation drive them unchanged.
"""

from vmts.policies.experts import MixtureOfExperts, gate_entropy, load_balance_loss
from vmts.policies.teachers import MoETeacher, PrivilegedTeacher, TSTeacher

__all__ = [
    "MixtureOfExperts",
    "MoETeacher",
    "PrivilegedTeacher",
    "TSTeacher",
    "gate_entropy",
    "load_balance_loss",
]
