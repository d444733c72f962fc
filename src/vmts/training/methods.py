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
| ``vmts_student`` | VMTS (Ours) | o_t, history, depth | CNN + GRU student of ``vmts_teacher``, MSE + Barlow Twins |
| ``vmts_student_no_bt`` | Ours w/o Barlow | o_t, history, depth | student of ``vmts_teacher``, MSE only |
| ``vmts_student_no_moe`` | Ours w/o MoE | o_t, history, depth | student of ``ts_teacher``, MSE + Barlow Twins |
| ``ts_student`` | TS | o_t, history, depth | student of ``ts_teacher``, MSE only (extreme-parkour phase 2) |
| ``pie`` | PIE | o_t, history, 2 depth frames | CNN + MLP with state estimators, one phase of PPO |

A student method names its teacher method; ``vmts train --method <student> --teacher CKPT`` distils
a checkpoint of that teacher (DAgger, ``vmts.algorithms.distillation``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from vmts.errors import ConfigError
from vmts.policies.pie import PIEActor
from vmts.policies.student import DepthStudent
from vmts.policies.teachers import MoETeacher, TSTeacher
from vmts.terrain.categories import CATEGORY_NAMES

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
    """Observation groups of the critic (none for a student)."""
    teacher_method: str = ""
    """Students: the method of the teacher they distil ("" for methods trained by RL)."""
    barlow_twins: bool = False
    """Students: add the Barlow Twins alignment of z_S with z_T to the action loss."""
    depth_frames: int = 0
    """Depth frames the actor sees (0: no camera); the trainer turns the camera on for it (:func:`apply_method`)."""
    loss_groups: tuple[str, ...] = ()
    """Observation groups the training loss reads beside the actor's and critic's (PIE: its estimator targets)."""
    model_kwargs: Callable[[TrainCfg], dict] | None = None
    """The actor class's own arguments, read from the training config (None: the MLP's alone)."""

    @property
    def observed_groups(self) -> tuple[str, ...]:
        """Every observation group training this method reads: actor, critic, teacher and loss groups, in order.

        The trainer's env computes, checks and stores just these (``LocomotionEnv(observed_groups=...)``).
        """
        teacher = get_method(self.teacher_method).actor_groups if self.is_student else ()
        return tuple(dict.fromkeys((*self.actor_groups, *self.critic_groups, *teacher, *self.loss_groups)))

    @property
    def is_student(self) -> bool:
        """Whether the method distils a teacher."""
        return bool(self.teacher_method)

    def actor_cfg(self, cfg: TrainCfg) -> dict:
        """The actor's rsl_rl config block for a training config."""
        block = {
            "class_name": self.actor_class,
            "hidden_dims": list(cfg.actor_hidden_dims),
            "activation": "elu",
            "obs_normalization": cfg.obs_normalization,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": cfg.init_noise_std},
        }
        if self.model_kwargs is not None:
            block.update(self.model_kwargs(cfg))
        return block


def _ts_teacher_kwargs(cfg: TrainCfg) -> dict:
    t = cfg.teacher
    return {"encoding_dim": t.encoding_dim, "encoder_hidden_dims": list(t.encoder_hidden_dims)}


def _moe_teacher_kwargs(cfg: TrainCfg) -> dict:
    t = cfg.teacher
    return {
        "encoding_dim": t.encoding_dim,
        "num_experts": t.num_experts,
        "expert_hidden_dims": list(t.expert_hidden_dims),
        "gate_hidden_dims": list(t.gate_hidden_dims),
        "gate_dim": t.gate_dim,
        "num_heads": t.num_heads,
        "load_balance_coef": t.load_balance_coef,
        "routing_coef": t.routing_coef,
        "category_prior_std": t.category_prior_std,
    }


def _student_kwargs(cfg: TrainCfg) -> dict:
    st = cfg.student
    return {
        "encoding_dim": cfg.teacher.encoding_dim,
        "depth_dim": st.depth_dim,
        "history_hidden_dims": list(st.history_hidden_dims),
        "history_dim": st.history_dim,
        "fusion_dim": st.fusion_dim,
        "rnn_hidden_dim": st.rnn_hidden_dim,
        "height_map_dim": cfg.env.height_map.size_x * cfg.env.height_map.size_y if st.height_map_coef > 0 else 0,
        "height_decoder_hidden_dims": list(st.height_decoder_hidden_dims),
    }


def _pie_kwargs(cfg: TrainCfg) -> dict:
    p = cfg.pie
    return {
        "depth_dim": p.depth_dim,
        "history_hidden_dims": list(p.history_hidden_dims),
        "history_dim": p.history_dim,
        "fusion_dim": p.fusion_dim,
        "vae_dim": p.vae_dim,
        "terrain_dim": p.terrain_dim,
        "decoder_hidden_dims": list(p.decoder_hidden_dims),
        "loss_weights": {
            "velocity": p.velocity_coef,
            "clearance": p.clearance_coef,
            "height_map": p.height_map_coef,
            "next_frame": p.next_frame_coef,
            "kl": p.kl_coef,
        },
    }


STUDENT_GROUPS = ("policy", "proprio_history", "depth")
"""What a student sees: o_t, the last L frames of o_t and the depth image (the robot's own sensors)."""
PIE_DEPTH_FRAMES = 2
"""PIE's actor sees the last 2 depth frames (and, like the students, the last 10 proprioceptive frames)."""

METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("blind", "Blind: PPO, proprioception-only actor, privileged critic", ("policy",), "MLPModel"),
        Method(
            "ts_teacher",
            "TS teacher: PPO, MLP encoder of privileged physics + height map, action head on [o_t, z_T]",
            ("policy", "privileged", "height_map"),
            TSTeacher,
            model_kwargs=_ts_teacher_kwargs,
        ),
        Method(
            "vmts_teacher",
            "VMTS teacher: PPO, terrain-gated mixture of 4 experts, action head on [o_t, z_T]",
            ("policy", "privileged", "height_map", "terrain_type"),
            MoETeacher,
            model_kwargs=_moe_teacher_kwargs,
        ),
        *(
            Method(
                name,
                summary,
                STUDENT_GROUPS,
                DepthStudent,
                "BarlowTwinsDistillation",
                critic_groups=(),
                teacher_method=teacher,
                barlow_twins=bt,
                depth_frames=1,
                loss_groups=("terrain_type",),
                model_kwargs=_student_kwargs,
            )
            for name, teacher, bt, summary in (
                (
                    "vmts_student",
                    "vmts_teacher",
                    True,
                    "VMTS student: depth CNN + GRU, MoE teacher, MSE + Barlow Twins",
                ),
                ("vmts_student_no_bt", "vmts_teacher", False, "VMTS w/o Barlow: MoE teacher, action MSE only"),
                ("vmts_student_no_moe", "ts_teacher", True, "VMTS w/o MoE: TS teacher, MSE + Barlow Twins"),
                ("ts_student", "ts_teacher", False, "TS: TS teacher, action MSE only (extreme-parkour phase 2)"),
            )
        ),
        Method(
            "pie",
            "PIE: one phase of PPO, depth CNN (2 frames) + 10-frame history with velocity, clearance, VAE and "
            "terrain estimators",
            STUDENT_GROUPS,
            PIEActor,
            "EstimatorPPO",
            depth_frames=PIE_DEPTH_FRAMES,
            loss_groups=("estimator_targets", "height_map"),
            model_kwargs=_pie_kwargs,
        ),
    )
}
"""Every method by name."""


def get_method(name: str) -> Method:
    """The method called ``name``.

    Raises:
        ConfigError: no such method.
    """
    if name not in METHODS:
        raise ConfigError(f"unknown method {name!r}; expected one of {sorted(METHODS)}")
    return METHODS[name]


def observed_groups(cfg: TrainCfg) -> tuple[str, ...]:
    """The observation groups a run of ``cfg`` reads: its method's, and a student's RL critic's (``rl_coef``)."""
    method = get_method(cfg.method)
    groups = method.observed_groups
    if method.is_student and cfg.student.rl_coef > 0:
        groups = tuple(dict.fromkeys((*groups, *get_method(method.teacher_method).critic_groups)))
    return groups


def apply_method(cfg: TrainCfg) -> TrainCfg:
    """Turn the depth camera on, with the method's frames, for a method whose actor sees depth (in place)."""
    method = get_method(cfg.method)
    if method.depth_frames:
        cfg.env.depth_camera.enabled = True
        cfg.env.depth_camera.frames = method.depth_frames
    return cfg


def rsl_rl_cfg(cfg: TrainCfg) -> dict:
    """The dict rsl_rl's ``construct_algorithm`` expects, for the config's method."""
    method = get_method(cfg.method)
    if method.is_student:
        return _distillation_cfg(cfg, method)
    algorithm = {"class_name": method.algorithm, **vars(cfg.ppo)}
    if method.algorithm == "EstimatorPPO" and cfg.pie.frame_blocks:
        algorithm["frame_group"] = "depth"
    return {
        "algorithm": algorithm,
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


def _terrain_loss_weights(cfg: TrainCfg) -> list[float] | None:
    """``student.terrain_loss_weights`` as one weight per terrain category, in category order (None: unweighted)."""
    weights = cfg.student.terrain_loss_weights
    if not weights:
        return None
    return [float(weights.get(name, 1.0)) for name in CATEGORY_NAMES[cfg.env.terrain_categories]]


def _distillation_cfg(cfg: TrainCfg, method: Method) -> dict:
    st, teacher = cfg.student, get_method(method.teacher_method)
    block: dict = {
        "algorithm": {
            "class_name": method.algorithm,
            "bt_coef": st.bt_coef if method.barlow_twins else 0.0,
            "bt_lambda": st.bt_lambda,
            "learning_rate": st.learning_rate,
            "gradient_length": st.gradient_length,
            "num_learning_epochs": st.num_learning_epochs,
            "max_grad_norm": st.max_grad_norm,
            "rollout_noise": st.rollout_noise,
            "teacher_rollout_fraction": st.teacher_rollout_fraction,
            "teacher_rollout_seed": cfg.env.seed,
            "height_map_coef": st.height_map_coef,
            "terrain_loss_weights": _terrain_loss_weights(cfg),
            "rl_coef": st.rl_coef,
            "rl_gamma": cfg.ppo.gamma,
            "rl_lam": cfg.ppo.lam,
            "rl_clip": cfg.ppo.clip_param,
            "loss_type": "mse",
        },
        "student": method.actor_cfg(cfg),
        "teacher": teacher.actor_cfg(cfg),
        "obs_groups": {"student": list(method.actor_groups), "teacher": list(teacher.actor_groups)},
        "num_steps_per_env": cfg.num_steps_per_env,
        "multi_gpu": None,
    }
    if st.rl_coef > 0:  # the RL term's critic, the teacher's (sizes and inputs) to start from its weights
        block["critic"] = {
            "obs_groups": list(teacher.critic_groups),
            "hidden_dims": list(cfg.critic_hidden_dims),
            "activation": "elu",
            "obs_normalization": cfg.obs_normalization,
        }
    return block
