"""Training configuration and the named presets (CPU-sized default, GPU-sized)."""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field

from vmts.envs.config import EnvCfg, validate_env_cfg
from vmts.errors import ConfigError
from vmts.terrain.categories import CATEGORY_NAMES
from vmts.training.lr_schedule import LR_SCHEDULES
from vmts.validation import check_once


@dataclass
class PPOCfg:
    """rsl_rl PPO hyper-parameters (rsl_rl's and legged_gym's defaults for locomotion)."""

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
class TeacherCfg:
    """Sizes of the privileged teachers (``ts_teacher``, ``vmts_teacher``); the paper gives none but K = 4.

    The defaults follow extreme-parkour's scan encoder ([128] hidden, 32-dim latent), sized for 2 CPU cores.
    """

    encoding_dim: int = 32
    """Size of the teacher encoding z_T (and of each expert's encoding)."""
    encoder_hidden_dims: tuple[int, ...] = (128,)
    """Hidden layers of the TS teacher's encoder of (o_p, m_t)."""
    num_experts: int = 4
    """Experts of the VMTS teacher (paper: 4)."""
    expert_hidden_dims: tuple[int, ...] = (64,)
    """Hidden layers of each expert MLP of s_t (4 x 64 = 256 hidden units in all, twice the TS encoder's
    128; [128] experts double the PPO update's cost on 2 cores, see benchmarks/methods.py)."""
    gate_hidden_dims: tuple[int, ...] = (128, 64)
    """Hidden layers of the gate network g (with its output layer, the paper's three layers)."""
    gate_dim: int = 32
    """Output size of g: the embedding size of the gate's multi-head attention."""
    num_heads: int = 4
    """Heads of the gate's multi-head attention."""
    load_balance_coef: float = 0.5
    """Weight of the load-balancing loss mean_i (u_i - 1/K)^2 on the gate's mean usage u (0 = off)."""
    routing_coef: float = 0.05
    """Weight of the mutual information I(T; E) between the terrain category and the gate on each batch,
    subtracted from PPO's loss (0 = off; ``vmts.policies.experts.batch_routing_information``)."""
    category_prior_std: float = 1.0
    """Initial spread of the gate's category prior, a learned logit per (category, expert) (0 = no prior).
    The three routing settings are chosen by measurement: ``docs/mixture_of_experts.md``."""


@dataclass
class StudentCfg:
    """The depth student and its distillation (the student methods; ``vmts.policies.student``).

    The student's encoding size, action head and normalizer follow its teacher, whose checkpoint
    ``vmts train --teacher CKPT`` names; the sizes here are the student's own.
    """

    depth_dim: int = 32
    """Depth CNN latent (extreme-parkour: 32)."""
    history_hidden_dims: tuple[int, ...] = (128,)
    """Hidden layers of the proprioceptive-history MLP."""
    history_dim: int = 64
    """History latent."""
    fusion_dim: int = 64
    """Fused GRU input."""
    rnn_hidden_dim: int = 128
    """GRU hidden size (extreme-parkour: 512 on a GPU)."""
    init_from_teacher: bool = True
    """Start the action head (and std, o_t normalizer) from the teacher's (extreme-parkour's start)."""
    bt_coef: float = 0.05
    """beta, weight of the Barlow Twins loss against the action MSE (for the Barlow Twins students)."""
    bt_lambda: float = 5e-3
    """lambda, weight of the Barlow Twins redundancy-reduction term (Zbontar et al.)."""
    learning_rate: float = 1e-3
    """Adam learning rate (rsl_rl's default); the start of the schedule."""
    lr_schedule: str = "constant"
    """``constant`` (rsl_rl's) or ``cosine``: anneal from ``learning_rate`` to ``final_learning_rate``
    over ``lr_decay_iterations``, then hold it (``vmts.training.lr_schedule``; not the paper's). A
    60-min student annealed over 1000 iterations fit its teacher's actions closer and survived the
    protocol less (78.0% of its teacher against 79.8-84.7% for three constant-rate seeds;
    docs/students.md)."""
    final_learning_rate: float = 1e-4
    """The cosine schedule's rate at and after ``lr_decay_iterations``."""
    lr_decay_iterations: int = 1000
    """Iterations of the cosine anneal (a 60-min student runs 1000-1260 on a quiet 2-core machine)."""
    gradient_length: int = 24
    """Steps per truncated backpropagation window (the whole 24-step rollout; a window longer than
    the rollout is the rollout)."""
    num_learning_epochs: int = 1
    """Passes over each rollout."""
    max_grad_norm: float = 1.0
    """Gradient clipping."""
    rollout_noise: bool = True
    """The student acts with its Gaussian's samples (std copied from the teacher; rsl_rl's DAgger) while
    collecting; False: with its mean, the deterministic policy that is evaluated and deployed
    (extreme-parkour's DAgger). The teacher labels with its mean either way. Sampled by default: a
    60-min student collecting with its mean lost the 15 cm step down and the 20 deg ramp down on the
    sim2sim courses (docs/students.md), the states off its path its noise had shown it."""
    height_map_coef: float = 0.0
    """gamma, weight of the height-map reconstruction loss: a decoder on the student's GRU output
    reconstructs the teacher's height map of every step (Miki et al. 2022's belief decoder; not the
    paper's). 0 (the default): no decoder, the paper's loss."""
    height_decoder_hidden_dims: tuple[int, ...] = (128,)
    """Hidden layers of the height-map decoder (with ``height_map_coef`` > 0)."""
    teacher_rollout_fraction: float = 0.0
    """Share of the robots the teacher drives while collecting, DAgger's mixture of the expert's and
    the learner's paths (Ross et al. 2011; a fixed random subset): the student then also learns from
    the states where the teacher's path goes, further up the stairs than its own falls let it. Every
    state is labelled by the teacher and learned from alike. 0 (the default): the student drives every
    robot; a 60-min student at 0.25 survived the protocol less (51.4 s against 59.8, docs/students.md)."""
    rl_coef: float = 0.0
    """Weight of the student's own PPO surrogate beside the imitation loss: its sampled actions scored
    by their advantages under the rewards of its teacher's env, with a critic on the privileged
    observations started from the teacher's (DAPG's and teacher-guided RL's mixture of imitation and
    policy gradient; ``vmts.algorithms.student_rl``). Not the paper's; 0 (the default): imitation only.
    Needs ``rollout_noise`` and ``teacher_rollout_fraction`` 0; the discount, lambda and clip range
    are the teacher's PPO settings. A 60-min student at 0.2 (its gradient about 40% of the imitation
    loss's) kept 79.8% of its teacher's protocol survival, inside the latency-0 seeds' 77.9-89.5%,
    and lost the 30 deg ramp of the sim2sim courses (docs/students.md)."""
    terrain_loss_weights: dict[str, float] = field(default_factory=dict)
    """Weight of the action-imitation loss of the robots on each terrain category, by its name in
    ``env.terrain_categories``' map (``paper``: plane, slope, rough, stairs, the last with the
    obstacles), e.g. ``--student.terrain-loss-weights stairs 2``; a category not named weighs 1, and
    each step's weights are normalised to a mean of 1 over its robots, so only where the gradient
    leans changes. Not the paper's; empty (the default): every robot alike. A 60-min student at
    ``stairs 2`` kept 85.9% of its teacher's protocol survival (unweighted seeds: 79.8-84.7%) but lost
    the 15 cm step of the sim2sim courses (docs/students.md)."""


@dataclass
class PIECfg:
    """PIE's actor (the ``pie`` method; ``vmts.policies.pie``, where each choice is explained)."""

    depth_dim: int = 32
    """Depth CNN latent (2 stacked frames in)."""
    history_hidden_dims: tuple[int, ...] = (128,)
    """Hidden layers of the proprioceptive-history MLP."""
    history_dim: int = 64
    """History latent."""
    fusion_dim: int = 128
    """Fused feature of the estimator heads."""
    vae_dim: int = 16
    """Implicit VAE latent."""
    terrain_dim: int = 16
    """Terrain latent (decoded into the height map)."""
    decoder_hidden_dims: tuple[int, ...] = (64,)
    """Hidden layers of the next-frame and height-map decoders."""
    velocity_coef: float = 1.0
    """Weight of the base-velocity regression."""
    clearance_coef: float = 1.0
    """Weight of the foot-clearance regression."""
    height_map_coef: float = 1.0
    """Weight of the height-map reconstruction."""
    next_frame_coef: float = 1.0
    """Weight of the next-frame reconstruction."""
    kl_coef: float = 1e-3
    """Weight of the VAE's KL term."""
    frame_blocks: bool = True
    """Shuffle PPO's mini-batches in blocks of the consecutive steps of one env that hold one depth frame,
    so each frame is encoded once (``vmts.algorithms.frame_blocks``); False: rsl_rl's shuffle of single steps."""


@dataclass
class TrainCfg:
    """One training run: the method, the env, the networks, the algorithm and the run bookkeeping."""

    method: str = "blind"
    """What to train (``vmts.training.methods.METHODS``): blind, ts_teacher, vmts_teacher, pie by PPO; the
    students vmts_student, vmts_student_no_bt, vmts_student_no_moe, ts_student by distillation."""
    env: EnvCfg = field(default_factory=EnvCfg)
    ppo: PPOCfg = field(default_factory=PPOCfg)
    teacher: TeacherCfg = field(default_factory=TeacherCfg)
    """Encoder and mixture-of-experts sizes of the teacher methods (a student copies its teacher's)."""
    student: StudentCfg = field(default_factory=StudentCfg)
    """The depth student and its distillation (student methods only)."""
    pie: PIECfg = field(default_factory=PIECfg)
    """PIE's actor and estimator losses (the pie method only)."""
    teacher_checkpoint: str = ""
    """Student methods: the teacher checkpoint to distil (``vmts train --teacher CKPT``)."""
    experiment: str = ""
    """Runs go to ``<log_root>/<experiment>/<timestamp>``; "" = ``p1_<terrain kind>_<method>``."""
    log_root: str = "logs"
    """Folder of all runs."""
    max_iterations: int = 1500
    """Total iterations of the run (each num_envs x num_steps_per_env samples); a resumed run
    continues from its checkpoint's iteration up to this total."""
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
    """Checkpoint (model_*.pt) to continue from, in its own run folder (metrics.csv goes on from
    the checkpoint's iteration, wall time included)."""
    init_from: str = ""
    """Checkpoint (model_*.pt) whose networks start this run: a fine-tune (``vmts train --init-from
    CKPT``), in a new run folder from iteration 0, under this run's own settings (another terrain mix,
    randomization or reward). Actor and critic (their observation normalizers included) are loaded,
    the optimizer state too where the checkpoint kept it; the curriculum starts afresh. The checkpoint
    must be of this method and observation layout."""

    def to_dict(self) -> dict:
        """Plain dict (for the dumped config and the checkpoint)."""
        return asdict(self)

    @property
    def experiment_name(self) -> str:
        """``experiment``, or ``p1_<terrain kind>_<method>`` when it is empty."""
        return self.experiment or f"{self.env.robot}_{self.env.terrain.kind}_{self.method}"


def _cpu() -> TrainCfg:
    """2-core CPU: 1024 envs, [128, 128] networks so the PPO update stays cheap.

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
    """2-core CPU on the terrain curriculum (any method; ``--method`` picks the model)."""
    cfg = _cpu()
    cfg.env.terrain.kind = "curriculum"
    return cfg


def _gpu() -> TrainCfg:
    """One NVIDIA GPU: 4096 robots on the curriculum, MuJoCo Warp physics, the paper's 4000 iterations.

    The depth camera's Warp kernel runs on the same device; the field's [512, 256, 128] networks; any method.
    """
    cfg = TrainCfg()
    cfg.env.num_envs = 4096
    cfg.env.terrain.kind = "curriculum"
    cfg.env.sim.backend = "mujoco_warp"
    cfg.env.sim.nconmax, cfg.env.sim.njmax = 64, 256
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
        ConfigError: the preset is unknown.

    """
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; expected one of {sorted(PRESETS)}")
    return copy.deepcopy(PRESETS[name]())


@check_once
def validate_train_cfg(cfg: TrainCfg) -> TrainCfg:
    """Check the run's values; raise ``ValueError`` naming the bad one.

    The method's name is checked where it is looked up (``vmts.training.methods.apply_method``, which
    the trainer calls first), so this module does not import the method registry that imports it.
    """
    validate_env_cfg(cfg.env)
    t = cfg.teacher
    for name in ("encoding_dim", "num_experts", "gate_dim", "num_heads"):
        v = getattr(t, name)
        if not isinstance(v, int) or v < 1:
            raise ConfigError(f"teacher.{name} must be an integer >= 1, got {v!r}")
    if t.gate_dim % t.num_heads:
        raise ConfigError(f"teacher.gate_dim {t.gate_dim} must be a multiple of teacher.num_heads {t.num_heads}")
    for name in ("load_balance_coef", "routing_coef", "category_prior_std"):
        if not getattr(t, name) >= 0:
            raise ConfigError(f"teacher.{name} must be >= 0, got {getattr(t, name)!r}")
    for name in ("velocity_coef", "clearance_coef", "height_map_coef", "next_frame_coef", "kl_coef"):
        v = getattr(cfg.pie, name)
        if not (isinstance(v, int | float) and v >= 0):
            raise ConfigError(f"pie.{name} must be a number >= 0, got {v!r}")
    for name in ("max_iterations", "num_steps_per_env", "save_interval"):
        v = getattr(cfg, name)
        if not isinstance(v, int) or v < 1:
            raise ConfigError(f"{name} must be an integer >= 1, got {v!r}")
    if cfg.max_minutes < 0:
        raise ConfigError(f"max_minutes must be >= 0, got {cfg.max_minutes!r}")
    _check_student(cfg.student)
    _check_terrain_loss_weights(cfg.student.terrain_loss_weights, cfg.env.terrain_categories)
    for name in ("actor_hidden_dims", "critic_hidden_dims"):
        dims = getattr(cfg, name)
        if not dims or any(not isinstance(d, int) or d < 1 for d in dims):
            raise ConfigError(f"{name} must be positive integers, got {dims!r}")
    if cfg.ppo.num_mini_batches < 1 or cfg.ppo.num_learning_epochs < 1:
        raise ConfigError(
            f"ppo.num_mini_batches and ppo.num_learning_epochs must be >= 1, "
            f"got {cfg.ppo.num_mini_batches!r}, {cfg.ppo.num_learning_epochs!r}"
        )
    if not cfg.ppo.learning_rate > 0:
        raise ConfigError(f"ppo.learning_rate must be > 0, got {cfg.ppo.learning_rate!r}")
    check_device(cfg.device)
    from vmts.outputs import check_folder

    check_folder(cfg.log_root, "--log-root")
    return cfg


def _check_student(st: StudentCfg) -> None:
    """The distillation's settings (every config has them; the student methods use them).

    Raises:
        ConfigError: naming the setting, its value and what it must be.
    """
    for name in (
        "depth_dim",
        "history_dim",
        "fusion_dim",
        "rnn_hidden_dim",
        "gradient_length",
        "num_learning_epochs",
        "lr_decay_iterations",
    ):
        v = getattr(st, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ConfigError(f"student.{name} must be an integer >= 1, got {v!r}")
    for name in ("bt_coef", "bt_lambda", "max_grad_norm", "height_map_coef"):
        if not getattr(st, name) >= 0:
            raise ConfigError(f"student.{name} must be >= 0, got {getattr(st, name)!r}")
    if not 0 <= st.teacher_rollout_fraction <= 1:
        raise ConfigError(f"student.teacher_rollout_fraction must be in [0, 1], got {st.teacher_rollout_fraction!r}")
    if not st.rl_coef >= 0:
        raise ConfigError(f"student.rl_coef must be >= 0, got {st.rl_coef!r}")
    if st.rl_coef > 0 and (not st.rollout_noise or st.teacher_rollout_fraction > 0):
        raise ConfigError(
            f"student.rl_coef {st.rl_coef!r} scores the student's own sampled actions: it needs "
            f"student.rollout_noise (got {st.rollout_noise!r}) and student.teacher_rollout_fraction 0 "
            f"(got {st.teacher_rollout_fraction!r})"
        )
    if not st.learning_rate > 0:
        raise ConfigError(f"student.learning_rate must be > 0, got {st.learning_rate!r}")
    if st.lr_schedule not in LR_SCHEDULES:
        raise ConfigError(f"student.lr_schedule must be one of {list(LR_SCHEDULES)}, got {st.lr_schedule!r}")
    if not st.final_learning_rate >= 0:
        raise ConfigError(f"student.final_learning_rate must be >= 0, got {st.final_learning_rate!r}")


def _check_terrain_loss_weights(weights: dict[str, float], categories: str) -> None:
    """Each named terrain category exists in the map ``categories`` and weighs >= 0.

    Raises:
        ConfigError: naming the unknown category or the bad weight, and what was expected.
    """
    names = CATEGORY_NAMES[categories]
    unknown = sorted(set(weights) - set(names))
    if unknown:
        raise ConfigError(
            f"student.terrain_loss_weights names {unknown}, not terrain categories of "
            f"env.terrain_categories={categories!r}; expected some of {list(names)}"
        )
    for name, w in weights.items():
        if not w >= 0:
            raise ConfigError(f"student.terrain_loss_weights[{name!r}] must be >= 0, got {w!r}")
    if weights and not any(weights.get(n, 1.0) > 0 for n in names):
        raise ConfigError(f"student.terrain_loss_weights {weights} weigh every terrain category 0")


def check_device(device: str) -> None:
    """Refuse a torch device that is not ``cpu`` or an available ``cuda[:i]``.

    Raises:
        ConfigError: naming the device and what this torch build offers.
    """
    import torch

    if device == "cpu":
        return
    if not (device == "cuda" or (device.startswith("cuda:") and device[5:].isdigit())):
        raise ConfigError(f"device must be 'cpu' or 'cuda[:i]', got {device!r}")
    if not torch.cuda.is_available():
        raise ConfigError(
            f"device {device!r} asked, but torch {torch.__version__} sees no CUDA GPU "
            f"(torch.version.cuda = {torch.version.cuda}); use --device cpu"
        )
    index = int(device[5:]) if ":" in device else 0
    if index >= torch.cuda.device_count():
        raise ConfigError(f"device {device!r} asked, but only {torch.cuda.device_count()} CUDA GPU(s) are visible")
