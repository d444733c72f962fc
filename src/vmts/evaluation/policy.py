"""Load a trained policy from a checkpoint for evaluation, playback and export."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import torch
from tensordict import TensorDict

from vmts.envs.locomotion import LocomotionEnv
from vmts.training.cfg_io import from_dict
from vmts.training.checkpoint import load_checkpoint
from vmts.training.config import TrainCfg
from vmts.training.runner import build_ppo

Policy = Callable[[TensorDict], torch.Tensor]
"""obs -> [N, 6] actions."""


def load_train_cfg(checkpoint: str | Path) -> tuple[TrainCfg, dict]:
    """The training config stored in a checkpoint, and the checkpoint itself."""
    data = load_checkpoint(checkpoint)
    return from_dict(TrainCfg, data["train_cfg"]), data


def load_policy(data: dict, train_cfg: TrainCfg, env: LocomotionEnv) -> Policy:
    """The deterministic actor (mean action, normalizer included) of a loaded checkpoint."""
    alg = build_ppo(env, _on_device(train_cfg, str(env.device)))
    alg.load(data, {"actor": True}, strict=True)
    alg.eval_mode()
    actor = alg.get_policy()

    def policy(obs: TensorDict) -> torch.Tensor:
        with torch.inference_mode():
            return actor(obs)

    return policy


def zero_policy(env: LocomotionEnv) -> Policy:
    """The zero-action baseline: PD targets at the default pose (a robot trying to stand)."""
    zeros = torch.zeros(env.num_envs, env.num_actions, device=env.device)
    return lambda obs: zeros


def _on_device(cfg: TrainCfg, device: str) -> TrainCfg:
    cfg.device = device
    return cfg
