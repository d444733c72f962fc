"""A run's algorithm: its method's rsl_rl configuration built over an env (training and evaluation)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from vmts.algorithms import build_algorithm
from vmts.training.methods import rsl_rl_cfg

if TYPE_CHECKING:
    from vmts.envs.locomotion import LocomotionEnv
    from vmts.training.config import TrainCfg
    from vmts.training.distributed import DistInfo


def build_algorithm_for(env: LocomotionEnv, cfg: TrainCfg, dist: DistInfo | None = None):
    """The config's method's algorithm (an rsl_rl algorithm), models and storage for ``env``.

    ``dist``: this process's rank in a data-parallel run (rsl_rl then averages gradients over ranks).
    """
    block = rsl_rl_cfg(cfg)
    block["multi_gpu"] = None if dist is None else dist.rsl_rl_cfg()
    return build_algorithm(env, block, cfg.device)
