"""The locomotion task and its pieces."""

from vmts.envs.config import EnvCfg, validate_env_cfg
from vmts.envs.locomotion import LocomotionEnv

__all__ = ["EnvCfg", "LocomotionEnv", "validate_env_cfg"]
