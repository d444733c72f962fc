"""Training configuration and the named presets (CPU-sized default, GPU-sized)."""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field

from vmts.envs.config import EnvCfg, validate_env_cfg


@dataclass
class PPOCfg:
    """rsl_rl PPO hyper-parameters (the field's defaults, see shared/reference/algorithms.md)."""

    clip_param: float = 0.2
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.01
    learning_rate: float = 1e-3
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    max_grad_norm: float = 1.0
    use_clipped_value_loss: bool = True
    use_mixed_precision: bool = False
    """bf16 autocast in the update; only pays on CPUs with AMX / AVX512-BF16 or on GPUs."""


@dataclass
class TrainCfg:
    """One training run: the env, the networks, PPO and the run bookkeeping."""

    env: EnvCfg = field(default_factory=EnvCfg)
    ppo: PPOCfg = field(default_factory=PPOCfg)
    experiment: str = "p1_flat_blind"
    """Runs go to ``<log_root>/<experiment>/<timestamp>``."""
    log_root: str = "logs"
    """Folder of all runs."""
    max_iterations: int = 1500
    """PPO iterations (each num_envs x num_steps_per_env samples)."""
    max_minutes: float = 0.0
    """Stop (and save) after this much wall time; 0 = no limit."""
    num_steps_per_env: int = 24
    """Rollout length per iteration."""
    save_interval: int = 50
    """Checkpoint every this many iterations (and at the end, and on Ctrl-C)."""
    actor_hidden_dims: tuple[int, ...] = (512, 256, 128)
    """Actor MLP."""
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    """Critic MLP."""
    init_noise_std: float = 1.0
    """Initial action std of the Gaussian policy."""
    obs_normalization: bool = True
    """Running mean/std normalization of actor and critic inputs."""
    device: str = "cpu"
    """Torch device of env tensors and networks ("cpu" or "cuda")."""
    torch_threads: int = 0
    """torch intra-op threads; 0 = all cores."""
    resume: str = ""
    """Checkpoint (model_*.pt) to continue from."""

    def to_dict(self) -> dict:
        """Plain dict (for the dumped config and the checkpoint)."""
        return asdict(self)


def _cpu() -> TrainCfg:
    """2-core CPU: 1024 envs, compact reward set, [128, 128] networks so the PPO update stays cheap.

    With the field's [512, 256, 128] the update takes ~1.7 s of a 2.6 s iteration on 2 cores;
    [128, 128] cuts it to ~0.4 s (benchmarks/env_throughput.py measures both).
    """
    cfg = TrainCfg()
    cfg.env.num_envs = 1024
    cfg.actor_hidden_dims = (128, 128)
    cfg.critic_hidden_dims = (128, 128)
    cfg.max_iterations = 3000
    cfg.max_minutes = 60.0
    return cfg


def _cpu_terrain() -> TrainCfg:
    """2-core CPU, blind policy on the terrain curriculum (critic sees the height map)."""
    cfg = _cpu()
    cfg.env.terrain.kind = "curriculum"
    cfg.experiment = "p1_terrain_blind"
    return cfg


def _gpu() -> TrainCfg:
    """GPU machine: 4096 envs, the field's [512, 256, 128] networks, the paper's 4000 iterations."""
    cfg = TrainCfg()
    cfg.env.num_envs = 4096
    cfg.device = "cuda"
    cfg.max_iterations = 4000
    return cfg


def _smoke() -> TrainCfg:
    """A few seconds: tests and CI."""
    cfg = TrainCfg()
    cfg.env.num_envs = 16
    cfg.actor_hidden_dims = (32, 32)
    cfg.critic_hidden_dims = (32, 32)
    cfg.max_iterations = 2
    cfg.num_steps_per_env = 8
    cfg.save_interval = 1
    cfg.experiment = "smoke"
    return cfg


PRESETS = {"cpu": _cpu, "cpu_terrain": _cpu_terrain, "gpu": _gpu, "smoke": _smoke}
"""Named starting points of ``vmts train --preset``."""


def preset(name: str) -> TrainCfg:
    """A fresh copy of a named preset.

    Raises:
        ValueError: the preset is unknown.

    """
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; expected one of {sorted(PRESETS)}")
    return copy.deepcopy(PRESETS[name]())


def validate_train_cfg(cfg: TrainCfg) -> TrainCfg:
    """Check the run's values; raise ``ValueError`` naming the bad one."""
    validate_env_cfg(cfg.env)
    for name in ("max_iterations", "num_steps_per_env", "save_interval"):
        v = getattr(cfg, name)
        if not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    if cfg.max_minutes < 0:
        raise ValueError(f"max_minutes must be >= 0, got {cfg.max_minutes!r}")
    for name in ("actor_hidden_dims", "critic_hidden_dims"):
        dims = getattr(cfg, name)
        if not dims or any(not isinstance(d, int) or d < 1 for d in dims):
            raise ValueError(f"{name} must be positive integers, got {dims!r}")
    if cfg.ppo.num_mini_batches < 1 or cfg.ppo.num_learning_epochs < 1:
        raise ValueError(
            f"ppo.num_mini_batches and ppo.num_learning_epochs must be >= 1, "
            f"got {cfg.ppo.num_mini_batches!r}, {cfg.ppo.num_learning_epochs!r}"
        )
    if not cfg.ppo.learning_rate > 0:
        raise ValueError(f"ppo.learning_rate must be > 0, got {cfg.ppo.learning_rate!r}")
    if not (cfg.device == "cpu" or cfg.device.startswith("cuda")):
        raise ValueError(f"device must be 'cpu' or 'cuda[:i]', got {cfg.device!r}")
    return cfg
