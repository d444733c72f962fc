"""Teacher-student distillation with a Barlow Twins alignment of the encodings (the paper's second phase).

A subclass of rsl_rl's ``Distillation`` (DAgger: the student acts, the frozen teacher labels every
visited state from its privileged observations). Its update walks the stored steps in order,
running the recurrent student step by step, and for every step adds

    L = MSE(a_S, a_T) + beta * BT(z_S, z_T) [+ gamma * MSE(decoder(h_S), m_t)]

where z_S is the student encoding of the step (with its graph) and z_T the teacher encoding of the
same stored observations, recomputed here under ``no_grad`` (rsl_rl's storage keeps only the
teacher's actions). beta = 0 gives the paper's "w/o Barlow" and TS students (action imitation only).
The last term, off by default (gamma = ``height_map_coef`` = 0), is not the paper's: the student's
height-map decoder reconstructs the privileged height map m_t stored with the step from the GRU
output h_S (Miki et al. 2022's belief decoder; :class:`~vmts.policies.student.DepthStudent`).
Also not the paper's and off by default: ``terrain_loss_weights`` weighs each robot's action MSE by
its terrain category t_p, the weights normalised to a mean of 1 over the step's robots, so that
the gradient leans towards the terrains it names at the same loss scale; the logged behaviour loss
stays the unweighted MSE, comparable across runs.
Also not the paper's and off by default (``rl_coef`` = 0): the student's own return, PPO's clipped
surrogate on its sampled actions with a critic on the privileged observations started from the
teacher's (:mod:`vmts.algorithms.student_rl`), added as ``rl_coef`` x L_clip.
Gradients are accumulated over ``gradient_length`` steps (truncated backpropagation through time),
as in rsl_rl. The teacher never receives a gradient and is never updated.

A student with a depth CNN (``depth_group`` and ``step_with_depth_latent``) has each window's
distinct images encoded once, in one batch (:func:`~vmts.policies.held_frames.encode_held_frames`):
the camera holds each frame for several policy steps, and the loss and gradients are the same
as encoding every step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import torch
from rsl_rl.algorithms import Distillation
from rsl_rl.env import VecEnv
from rsl_rl.models import MLPModel
from tensordict import TensorDict
from torch import nn

from vmts.algorithms.barlow_twins import DEFAULT_LAMBDA, barlow_twins_loss
from vmts.algorithms.student_rl import StudentReturns
from vmts.errors import ConfigError
from vmts.policies.held_frames import encode_held_frames


class BarlowTwinsDistillation(Distillation):
    """rsl_rl's ``Distillation`` whose loss adds ``bt_coef`` x Barlow Twins(z_S, z_T).

    Args:
        bt_coef: beta, the weight of the Barlow Twins term (0 = action imitation only).
        bt_lambda: lambda, the weight of its redundancy-reduction term.
        rollout_noise: the student acts with samples of its Gaussian while collecting (rsl_rl's
            DAgger); False: with its mean, the policy that is evaluated and deployed.
        teacher_rollout_fraction: share of the robots that the teacher drives while collecting
            (DAgger's mixture, Ross et al. 2011: states of the expert's path beside the learner's);
            a fixed random subset, drawn once from ``teacher_rollout_seed``. Every robot's states
            are labelled by the teacher and learned from alike; only who moves the robot differs.
        height_map_coef: gamma, the weight of the height-map reconstruction loss (0: none; the
            student then needs its decoder).
        height_map_group: the observation group of the reconstructed height map [B, P].
        terrain_loss_weights: the weight of the behaviour loss of a robot on each terrain category,
            in category order (None: every robot alike); each >= 0 and not all 0.
        terrain_group: the observation group of the one-hot terrain category [B, C] they index.
        rl_coef: weight of the student's PPO surrogate (0: none, the paper's loss); > 0 needs
            ``rollout_noise``, no teacher-driven robots, and a critic (:meth:`attach_critic`, which
            :meth:`construct_algorithm` does from a ``critic`` block).
        rl_gamma: its discount per step.
        rl_lam: its GAE lambda.
        rl_clip: its ratio clipping range.
        *args, **kwargs: rsl_rl's ``Distillation`` arguments.
    """

    student: Any
    """The depth student (``vmts.policies.student.DepthStudent``; rsl_rl types it as its base model)."""
    teacher: Any
    """The frozen teacher (a ``vmts.policies.teachers`` model)."""

    def __init__(
        self,
        *args,
        bt_coef: float = 0.0,
        bt_lambda: float = DEFAULT_LAMBDA,
        rollout_noise: bool = True,
        teacher_rollout_fraction: float = 0.0,
        teacher_rollout_seed: int = 0,
        height_map_coef: float = 0.0,
        height_map_group: str = "height_map",
        terrain_loss_weights: Sequence[float] | None = None,
        terrain_group: str = "terrain_type",
        rl_coef: float = 0.0,
        rl_gamma: float = 0.99,
        rl_lam: float = 0.95,
        rl_clip: float = 0.2,
        **kwargs,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.rollout_noise = bool(rollout_noise)
        if not rl_coef >= 0:
            raise ConfigError(f"rl_coef must be >= 0, got {rl_coef!r}")
        if rl_coef > 0 and not rollout_noise:
            raise ConfigError(f"rl_coef {rl_coef!r} needs the student to sample its actions (rollout_noise)")
        if rl_coef > 0 and teacher_rollout_fraction > 0:
            raise ConfigError(
                f"rl_coef {rl_coef!r} needs the student to drive every robot, got teacher_rollout_fraction "
                f"{teacher_rollout_fraction!r}"
            )
        self.rl_coef = float(rl_coef)
        self.rl_settings = {"gamma": rl_gamma, "lam": rl_lam, "clip": rl_clip}
        self.returns: StudentReturns | None = None
        """The critic and rollout buffers of the RL term (None without it)."""
        if not 0.0 <= teacher_rollout_fraction <= 1.0:
            raise ConfigError(f"teacher_rollout_fraction must be in [0, 1], got {teacher_rollout_fraction!r}")
        self.teacher_rollout_fraction = float(teacher_rollout_fraction)
        self.teacher_rollout_seed = int(teacher_rollout_seed)
        self.teacher_drives: torch.Tensor | None = None
        """[B] bool, the robots the teacher drives (made at the first step, when B is known)."""
        if not bt_coef >= 0:
            raise ConfigError(f"bt_coef must be >= 0, got {bt_coef!r}")
        self.bt_coef = float(bt_coef)
        self.bt_lambda = float(bt_lambda)
        if not height_map_coef >= 0:
            raise ConfigError(f"height_map_coef must be >= 0, got {height_map_coef!r}")
        if height_map_coef > 0 and getattr(self.student, "height_map_decoder", None) is None:
            raise ConfigError(
                f"height_map_coef {height_map_coef!r} needs a student with a height-map decoder (height_map_dim > 0)"
            )
        self.height_map_coef = float(height_map_coef)
        self.height_map_group = height_map_group
        self.terrain_loss_weights: torch.Tensor | None = None
        """[C] the behaviour loss's weight per terrain category (None: unweighted)."""
        if terrain_loss_weights is not None:
            weights = torch.as_tensor(list(terrain_loss_weights), dtype=torch.float32, device=self.device)
            if weights.ndim != 1 or weights.numel() == 0 or not bool((weights >= 0).all()) or not weights.sum() > 0:
                raise ConfigError(
                    f"terrain_loss_weights must be one weight >= 0 per terrain category, not all 0; "
                    f"got {list(terrain_loss_weights)!r}"
                )
            self.terrain_loss_weights = weights
        self.terrain_group = terrain_group
        for p in self.teacher.parameters():
            p.requires_grad_(False)

    @staticmethod
    def construct_algorithm(obs: TensorDict, env: VecEnv, cfg: dict, device: str) -> BarlowTwinsDistillation:
        """rsl_rl's construction, then the critic of a ``critic`` block (its ``obs_groups`` and ``MLPModel`` settings).

        Raises:
            ConfigError: ``rl_coef`` > 0 without a ``critic`` block, or a block without it.
        """
        critic_cfg = dict(cfg.pop("critic", None) or {})
        alg = cast("BarlowTwinsDistillation", Distillation.construct_algorithm(obs, env, cfg, device))
        if bool(critic_cfg) != (alg.rl_coef > 0):
            raise ConfigError(
                f"a critic block goes with rl_coef > 0 and only then; got rl_coef {alg.rl_coef!r} and "
                f"{'a' if critic_cfg else 'no'} critic block"
            )
        if critic_cfg:
            groups = {"critic": list(critic_cfg.pop("obs_groups", ["critic"]))}
            alg.attach_critic(MLPModel(obs, groups, "critic", 1, **critic_cfg), env.num_envs, env.num_actions)
        return alg

    def attach_critic(self, critic: nn.Module, num_envs: int, num_actions: int) -> None:
        """Give the RL term its critic V(o) (one output) and buffers for rollouts of ``num_envs`` robots.

        Raises:
            ConfigError: a data-parallel run (the critic's gradients are not averaged over processes).
        """
        if self.is_multi_gpu:
            raise ConfigError("the student's RL term (rl_coef > 0) trains its critic in one process, not in torchrun")
        self.returns = StudentReturns(
            critic,
            self.storage.num_transitions_per_env,
            num_envs,
            num_actions,
            learning_rate=self.learning_rate,
            max_grad_norm=self.max_grad_norm or 0.0,
            device=self.device,
            **self.rl_settings,
        )

    def init_critic_from(self, teacher_checkpoint: dict) -> None:
        """Start the RL term's critic from the teacher checkpoint's (``critic_state_dict``; a no-op without the term).

        Raises:
            ConfigError: the checkpoint holds no critic.
        """
        if self.returns is None:
            return
        theirs = teacher_checkpoint.get("critic_state_dict")
        if theirs is None:
            raise ConfigError("the student's RL term starts its critic from the teacher's; the checkpoint has none")
        mine = self.returns.critic.state_dict()
        shapes = {k: list(v.shape) for k, v in theirs.items() if k.endswith("weight")}
        if shapes != {k: list(v.shape) for k, v in mine.items() if k.endswith("weight")}:
            raise ConfigError(
                f"the student's RL critic must have its teacher's sizes to start from its weights: the teacher's "
                f"layers are {shapes}; set --critic-hidden-dims to its hidden sizes"
            )
        self.returns.critic.load_state_dict(theirs, strict=True)

    def act(self, obs: TensorDict) -> torch.Tensor:
        """[B, A] the actions that move the robots: the student's, or the teacher's where it drives.

        The student's are sampled, or its mean without ``rollout_noise``; the teacher's its mean.
        Stores them, the teacher's mean actions (the labels) and the observations. The student steps
        on every robot, so its memory follows the path of each, the teacher's included.
        """
        student = self.student(obs, stochastic_output=self.rollout_noise).detach()
        if self.returns is not None:
            self.returns.record_action(obs, student, self.student.output_mean, self.student.output_std)
        teacher = self.teacher(obs).detach()
        if self.teacher_rollout_fraction > 0:
            student = torch.where(self._teacher_drives(student.shape[0], student.device)[:, None], teacher, student)
        self.transition.actions = student
        self.transition.privileged_actions = teacher
        self.transition.observations = obs
        return self.transition.actions

    def _teacher_drives(self, num_envs: int, device: torch.device) -> torch.Tensor:
        """[B] bool: round(fraction x B) robots, a random subset drawn once from the seed."""
        if self.teacher_drives is None or self.teacher_drives.shape[0] != num_envs:
            g = torch.Generator().manual_seed(self.teacher_rollout_seed)
            chosen = torch.randperm(num_envs, generator=g)[: round(self.teacher_rollout_fraction * num_envs)]
            mask = torch.zeros(num_envs, dtype=torch.bool)
            mask[chosen] = True
            self.teacher_drives = mask.to(device)
        return self.teacher_drives

    def process_env_step(
        self, obs: TensorDict, rewards: torch.Tensor, dones: torch.Tensor, extras: dict[str, torch.Tensor]
    ) -> None:
        """rsl_rl's, and the step's rewards and ends for the RL term."""
        if self.returns is not None:
            self.returns.record_step(rewards, dones, extras)
        super().process_env_step(obs, rewards, dones, extras)

    def compute_returns(self, obs: TensorDict) -> None:
        """The RL term's advantages (rsl_rl's distillation has none to compute)."""
        if self.returns is not None:
            self.returns.compute_returns(obs)

    def update(self) -> dict[str, float]:
        """One pass over the rollout; returns the mean behaviour loss and the other terms' parts."""
        self.num_updates += 1
        sums = {
            "behavior": 0.0,
            "barlow_twins": 0.0,
            "bt_on_diagonal": 0.0,
            "bt_off_diagonal": 0.0,
            "height_map": 0.0,
            "rl_surrogate": 0.0,
        }
        count = 0
        loss: torch.Tensor | float = 0.0
        for _ in range(self.num_learning_epochs):
            self.student.reset(hidden_state=self.last_hidden_states[0])
            self.teacher.reset(hidden_state=self.last_hidden_states[1])
            self.student.detach_hidden_state()
            storage = self.storage
            num_steps = storage.num_transitions_per_env
            for start in range(0, num_steps, self.gradient_length):
                window = range(start, min(start + self.gradient_length, num_steps))
                depth_latents = self._depth_latents(window)
                for k, i in enumerate(window):  # k: step in the window, i: step in the rollout
                    obs = storage.observations[i]
                    if depth_latents is None:
                        actions = self.student(obs)
                    else:
                        actions = self.student.step_with_depth_latent(obs, depth_latents[k])
                    behavior = self.loss_fn(actions, storage.privileged_actions[i])
                    step_loss = behavior
                    if self.terrain_loss_weights is not None:
                        step_loss = self._terrain_weighted_mse(actions, storage.privileged_actions[i], obs)
                    if self.bt_coef > 0:
                        with torch.no_grad():
                            z_t = self.teacher.encode(obs)
                        bt = barlow_twins_loss(self.student.last_encoding, z_t, self.bt_lambda)
                        step_loss = step_loss + self.bt_coef * bt.loss
                        sums["barlow_twins"] += bt.loss.item()
                        sums["bt_on_diagonal"] += bt.on_diagonal.item()
                        sums["bt_off_diagonal"] += bt.off_diagonal.item()
                    if self.height_map_coef > 0:
                        target = obs[self.height_map_group]
                        recon = nn.functional.mse_loss(self.student.decode_height_map(), target)
                        step_loss = step_loss + self.height_map_coef * recon
                        sums["height_map"] += recon.item()
                    if self.returns is not None:
                        surrogate = self.returns.surrogate(i, storage.actions[i], actions)
                        step_loss = step_loss + self.rl_coef * surrogate
                        sums["rl_surrogate"] += surrogate.item()
                    loss = loss + step_loss
                    sums["behavior"] += behavior.item()
                    count += 1
                    dones = storage.dones[i].view(-1)
                    self.student.reset(dones)
                    self.teacher.reset(dones)
                    self.student.detach_hidden_state(dones)
                self._step(cast(torch.Tensor, loss))  # the window's summed loss (windows are never empty)
                loss = 0.0
        self.last_hidden_states = (self.student.get_hidden_state(), self.teacher.get_hidden_state())
        self.student.detach_hidden_state()
        self.student.update_normalization(self.storage.observations.flatten(0, 1))
        value_loss = None if self.returns is None else self.returns.update_critic(self.storage.observations)
        self.storage.clear()
        out = {k: v / max(count, 1) for k, v in sums.items()}
        if value_loss is None:
            out.pop("rl_surrogate")
        else:
            out["value_function"] = value_loss
        if self.bt_coef == 0:
            for k in ("barlow_twins", "bt_on_diagonal", "bt_off_diagonal"):
                out.pop(k)
        if self.height_map_coef == 0:
            out.pop("height_map")
        return out

    def save(self) -> dict:
        """rsl_rl's parts, and the RL term's critic and its optimizer."""
        saved = super().save()
        if self.returns is not None:
            saved["critic_state_dict"] = self.returns.critic.state_dict()
            saved["critic_optimizer_state_dict"] = self.returns.optimizer.state_dict()
        return saved

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        """rsl_rl's, and the RL term's critic wherever the student loads (its optimizer with the student's).

        A student checkpoint without the term's critic (one distilled without it, fine-tuned with it)
        leaves the critic as it is: the trainer starts it from the teacher's.

        Raises:
            ConfigError: a whole run's checkpoint (``load_cfg`` None: a resume) without the term's critic.
        """
        out = super().load(loaded_dict, load_cfg, strict)
        loads_student = "student_state_dict" in loaded_dict if load_cfg is None else load_cfg.get("student")
        if self.returns is not None and loads_student:
            if "critic_state_dict" not in loaded_dict:
                if load_cfg is None:
                    raise ConfigError("this run has the student's RL term (rl_coef > 0); its checkpoint has no critic")
                return out
            self.returns.critic.load_state_dict(loaded_dict["critic_state_dict"], strict=strict)
            if (load_cfg is None or load_cfg.get("optimizer")) and "critic_optimizer_state_dict" in loaded_dict:
                self.returns.optimizer.load_state_dict(loaded_dict["critic_optimizer_state_dict"])
        return out

    def _terrain_weighted_mse(self, actions: torch.Tensor, labels: torch.Tensor, obs: TensorDict) -> torch.Tensor:
        """:func:`terrain_weighted_mse` of the step, its categories read from ``obs[terrain_group]``.

        Raises:
            ConfigError: the observations lack the group, or its width is not the weights'.
        """
        weights = cast(torch.Tensor, self.terrain_loss_weights)
        if self.terrain_group not in obs:
            raise ConfigError(
                f"terrain_loss_weights need the observation group {self.terrain_group!r}; got {sorted(obs.keys())}"
            )
        category = obs[self.terrain_group]
        if category.shape[-1] != weights.numel():
            raise ConfigError(
                f"terrain_loss_weights has {weights.numel()} weights for the {category.shape[-1]} terrain categories "
                f"of {self.terrain_group!r}"
            )
        return terrain_weighted_mse(actions, labels, category, weights)

    def _depth_latents(self, window: range) -> torch.Tensor | None:
        """[T, B, depth_dim] latents of the window's stored images (None for a student without a CNN)."""
        group = getattr(self.student, "depth_group", None)
        if group is None or not hasattr(self.student, "step_with_depth_latent"):
            return None
        depth = self.storage.observations[window.start : window.stop][group]
        return encode_held_frames(self.student.depth_encoder, depth)

    def _step(self, loss: torch.Tensor) -> None:
        self.optimizer.zero_grad()
        loss.backward()
        if self.is_multi_gpu:
            self.reduce_parameters()
        if self.max_grad_norm:
            nn.utils.clip_grad_norm_(self.student.parameters(), self.max_grad_norm)
        self.optimizer.step()
        self.student.detach_hidden_state()


def terrain_weighted_mse(
    actions: torch.Tensor, labels: torch.Tensor, category: torch.Tensor, weights: torch.Tensor
) -> torch.Tensor:
    """The action MSE with each robot's term weighted by its terrain category, the weights averaging 1.

    sum_b w_b * mean_a (a_S - a_T)^2 / sum_b w_b, with w_b = category_b . weights: equal weights give
    the plain MSE, and scaling every weight leaves it unchanged.

    Args:
        actions: [B, A] the student's actions.
        labels: [B, A] the teacher's.
        category: [B, C] each robot's one-hot terrain category.
        weights: [C] the weight of each category (>= 0).

    Returns:
        [] the weighted loss (0 where every robot of the step weighs 0).
    """
    w = category @ weights  # [B]
    per_robot = (actions - labels).square().mean(dim=-1)  # [B]
    return (w * per_robot).sum() / w.sum().clamp_min(1e-8)
