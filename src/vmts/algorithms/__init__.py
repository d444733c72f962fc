"""Learning algorithms, built by name: rsl_rl's PPO, PPO with state estimators (PIE), distillation with Barlow Twins.

PPO masks void transitions out of its update (the env's NaN guard).

The trainer knows an algorithm only through rsl_rl's interface (``act``, ``process_env_step``,
``compute_returns``, ``update``, ``save``, ``load``, ``get_policy``); the method registry
(``vmts.training.methods``) says which algorithm and models a method uses.
"""

from __future__ import annotations

import contextlib
import io
from typing import Any

from rsl_rl.algorithms import PPO
from rsl_rl.env import VecEnv

from vmts.algorithms.distillation import BarlowTwinsDistillation
from vmts.algorithms.estimator_ppo import EstimatorPPO
from vmts.algorithms.ppo import MaskedPPO
from vmts.errors import ConfigError

ALGORITHMS: dict[str, Any] = {  # classes with rsl_rl's construct_algorithm
    "PPO": MaskedPPO,
    "EstimatorPPO": EstimatorPPO,
    "BarlowTwinsDistillation": BarlowTwinsDistillation,
}
"""Algorithms by the ``class_name`` of their config block (``PPO`` is rsl_rl's, masking void steps)."""


def build_algorithm(env: VecEnv, rsl_rl_cfg: dict, device: str) -> PPO | BarlowTwinsDistillation:
    """Construct the algorithm, its models and storage for ``env`` from an rsl_rl config dict.

    Raises:
        ConfigError: the algorithm is unknown.
    """
    name = rsl_rl_cfg["algorithm"]["class_name"]
    if name not in ALGORITHMS:
        raise ConfigError(f"unknown algorithm {name!r}; expected one of {sorted(ALGORITHMS)}")
    cfg = {**rsl_rl_cfg, "algorithm": {**rsl_rl_cfg["algorithm"], "class_name": ALGORITHMS[name]}}
    with contextlib.redirect_stdout(io.StringIO()):  # rsl_rl prints whole model reprs while constructing
        return ALGORITHMS[name].construct_algorithm(env.get_observations(), env, cfg, device)
