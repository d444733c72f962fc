"""Load a trained policy from a checkpoint for evaluation, playback and export."""

from __future__ import annotations

from typing import Any, Protocol

import torch
from tensordict import TensorDict

from vmts.envs.config import EnvCfg
from vmts.envs.locomotion import LocomotionEnv
from vmts.training.build import build_algorithm_for
from vmts.training.checkpoint import CheckpointError, check_compatible, load_train_cfg
from vmts.training.config import TrainCfg
from vmts.training.methods import get_method


class Policy(Protocol):
    """obs -> [N, 6] actions, and ``reset(dones)`` after each env step (zeroes a recurrent state)."""

    def __call__(self, obs: TensorDict) -> torch.Tensor:
        """[N, 6] actions for the observations."""
        ...

    def reset(self, dones: torch.Tensor) -> None:
        """Forget the recurrent state of the envs that are done."""
        ...


__all__ = ["Policy", "load_policy", "load_train_cfg", "make_policy", "single_robot_setup", "zero_policy"]


def load_policy(data: dict, train_cfg: TrainCfg, env: LocomotionEnv) -> Policy:
    """The deterministic actor (mean action, normalizer included) of a loaded checkpoint.

    The model is rebuilt from the checkpoint's method and config alone.

    Raises:
        CheckpointError: the env's observation layout is not the one the actor was trained on.
    """
    path = data.get("_path", "<checkpoint>")
    method = get_method(train_cfg.method)
    check_compatible(data, path, train_cfg.method, env, method.actor_groups)
    alg = build_algorithm_for(env, _on_device(train_cfg, str(env.device)))
    try:
        alg.load(data, {"student": True} if method.is_student else {"actor": True}, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"checkpoint {path!r} does not fit the {train_cfg.method!r} actor: {exc}") from exc
    alg.eval_mode()
    return _ActorPolicy(alg.get_policy())


class _ActorPolicy:
    """The deterministic actor of a checkpoint; recurrent actors keep their state between calls."""

    actor: Any
    """The rsl_rl model (its ``reset`` and forward are the model class's own)."""

    def __init__(self, actor: torch.nn.Module) -> None:
        self.actor = actor

    def __call__(self, obs: TensorDict) -> torch.Tensor:
        with torch.inference_mode():
            return self.actor(obs)

    def reset(self, dones: torch.Tensor) -> None:
        """Zero the recurrent state of envs that were reset."""
        with torch.inference_mode():  # the state was made under inference mode
            self.actor.reset(dones)


class _ZeroPolicy:
    """Zero actions, no state."""

    def __init__(self, env: LocomotionEnv) -> None:
        self.zeros = torch.zeros(env.num_envs, env.num_actions, device=env.device)

    def __call__(self, obs: TensorDict) -> torch.Tensor:
        return self.zeros

    def reset(self, dones: torch.Tensor) -> None:
        """Nothing to reset."""


def zero_policy(env: LocomotionEnv) -> Policy:
    """The zero-action baseline: PD targets at the default pose (a robot trying to stand)."""
    return _ZeroPolicy(env)


def single_robot_setup(checkpoint: str, duration_s: float, seed: int) -> tuple[TrainCfg | None, dict | None, EnvCfg]:
    """Config of a one-robot recording: the checkpoint's env (or the default env), nominal physics.

    Commands are not resampled, the yaw rate is not driven by a heading, and no timeout falls within
    ``duration_s``.

    Returns:
        The training config and checkpoint (None, None without a checkpoint) and the env config.
    """
    if checkpoint:
        train_cfg, data = load_train_cfg(checkpoint)
        env_cfg = train_cfg.env
    else:
        train_cfg, data, env_cfg = None, None, EnvCfg()
    env_cfg.num_envs, env_cfg.seed = 1, seed
    env_cfg.episode_length_s = duration_s + 1.0
    env_cfg.randomization.enabled = False
    env_cfg.commands.resampling_time_s = 1e9
    env_cfg.commands.heading_command = False  # the recording's fixed (v_x, v_y, yaw rate) command stands
    return train_cfg, data, env_cfg


def make_policy(data: dict | None, train_cfg: TrainCfg | None, env: LocomotionEnv) -> Policy:
    """The checkpoint's policy, or the zero-action robot without a checkpoint."""
    return zero_policy(env) if data is None or train_cfg is None else load_policy(data, train_cfg, env)


def _on_device(cfg: TrainCfg, device: str) -> TrainCfg:
    cfg.device = device
    return cfg
