"""The depth student: a CNN on the depth image and an MLP on the proprioceptive history, fused into a GRU.

The paper's student (Sec. II "Student Policy") sees only what the robot has: the last L frames of
o_t and the current depth image. Its layout follows extreme-parkour's phase-2 student, sized for a
64 x 40 image and 2 CPU cores:

    depth [1, H, W] --DepthEncoder--> 32 ─┐
    history [L, 29] --MLP-----------> 64 ─┴─ MLP -> fusion (64) -> GRU (128) -> Linear -> z_S (32)
    action head: MLP on [o_t, z_S] -> mean of one Gaussian with learned std (as the teachers')
    height-map decoder (training only, optional): MLP on the GRU output -> the teacher's height map

The height-map decoder is not in the paper; it is the belief decoder of Miki et al. (2022,
"Learning robust perceptive locomotion for quadrupedal robots in the wild"), whose recurrent
student reconstructs the privileged height samples from its memory. Its loss (weighted by
``student.height_map_coef`` in the distillation) asks the GRU to keep the terrain it saw: the
camera loses the ground within 0.11 m of the base, so the edge under a foot is a memory. It is
neither exported nor run in deployment.

The student encoding z_S has the size of the teacher encoding z_T, so the Barlow Twins loss can
align them and the teacher's action head fits the student's ([o_t, z] of the same size):
:meth:`DepthStudent.init_head_from` copies it (extreme-parkour starts its student from the
teacher's actor). Proprioception (o_t and every history frame) is normalized by one running
normalizer of o_t; the depth image comes normalized to [-0.5, 0.5] from the camera.

The GRU runs one policy step at a time in rollouts and in rsl_rl's distillation update (which
walks the stored steps in order); its hidden state is zeroed for envs that are done
(``reset(dones)``) and detached for truncated backpropagation (``detach_hidden_state``).

The camera refreshes at 10 Hz and the policy runs at 50 Hz, so four steps in five hand the same
image again. The CNN, the student's main cost, runs once per image: in rollouts (no gradient) the
latent of an env whose image is unchanged is reused (:meth:`DepthStudent.depth_latent`); the
distillation update encodes each distinct image of a window once (:func:`~vmts.policies.held_frames.encode_held_frames`)
and passes the latents in (:meth:`DepthStudent.step_with_depth_latent`). Both give the same
numbers as encoding every step.
"""

from __future__ import annotations

import copy
from typing import Any, cast

import torch
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP, RNN, HiddenState
from tensordict import TensorDict
from torch import nn

from vmts.errors import ConfigError
from vmts.policies.deterministic import deterministic_output
from vmts.policies.held_frames import HeldFrameCache


class DepthEncoder(nn.Module):
    """extreme-parkour's depth backbone at 64 x 40: Conv 5x5 - MaxPool 2 - ELU - Conv 3x3 - MaxPool 2 - ELU - FC - FC.

    extreme-parkour's second stage has no pooling on its 87 x 58 image; a second pooling here keeps
    the first fully connected layer at 32 x 8 x 14 = 3584 inputs for 64 x 40 (instead of 28 k).

    Args:
        height: Image rows.
        width: Image columns.
        output_dim: Size of the depth latent.
        channels: Channels of the two convolutions.
        hidden_dim: Width of the fully connected layer before the output.
        frames: Input channels: depth frames stacked (the students: 1; PIE: 2).
    """

    def __init__(
        self,
        height: int,
        width: int,
        output_dim: int = 32,
        channels: tuple[int, int] = (16, 32),
        hidden_dim: int = 128,
        frames: int = 1,
    ) -> None:
        super().__init__()
        if height < 12 or width < 12:
            raise ConfigError(f"the depth encoder needs images of at least 12 x 12 pixels, got {width} x {height}")
        self.conv = nn.Sequential(
            nn.Conv2d(frames, channels[0], kernel_size=5),
            nn.MaxPool2d(2),
            nn.ELU(),
            nn.Conv2d(channels[0], channels[1], kernel_size=3),
            nn.MaxPool2d(2),
            nn.ELU(),
            nn.Flatten(),
        )
        # channels-last convolutions run 2.5x faster forward and backward on a CPU (oneDNN);
        # the parameters keep that layout through state-dict loads, copies and .to(device)
        self.conv.to(memory_format=torch.channels_last)  # ty: ignore[no-matching-overload]  (torch's stubs lack it)
        with torch.no_grad():
            flat = self.conv(torch.zeros(1, frames, height, width)).shape[1]
        self.fc = nn.Sequential(nn.Linear(flat, hidden_dim), nn.ELU(), nn.Linear(hidden_dim, output_dim))
        self.image_shape = (frames, height, width)

    def forward(self, depth: torch.Tensor) -> torch.Tensor:
        """[B, F, H, W] depth (normalized) -> [B, output_dim]."""
        return self.fc(self.conv(depth.contiguous(memory_format=torch.channels_last)))


class DepthStudent(MLPModel):
    """Recurrent Gaussian actor on depth and proprioceptive history (rsl_rl's model interface).

    Args:
        obs: Observation groups (their sizes are read here).
        obs_groups: rsl_rl's map of observation sets to groups.
        obs_set: This model's set ("student" in distillation, "actor" for export and evaluation).
        output_dim: Number of actions.
        hidden_dims: Hidden layers of the action head (the teacher's, to copy its head).
        activation: Activation of the MLPs.
        obs_normalization: Running mean/std normalization of o_t (and of the history frames).
        distribution_cfg: rsl_rl distribution of the actions (a Gaussian).
        proprio_group: The group o_t [B, D].
        history_group: The group of the last L frames of o_t [B, L, D].
        depth_group: The depth image group [B, 1, H, W].
        encoding_dim: Size of z_S (= the teacher's z_T).
        depth_dim: Size of the depth latent.
        history_hidden_dims: Hidden layers of the history MLP.
        history_dim: Size of the history latent.
        fusion_dim: Size of the fused input of the GRU.
        rnn_hidden_dim: GRU hidden size.
        height_map_dim: Points of the height map the decoder reconstructs (0: no decoder).
        height_decoder_hidden_dims: Hidden layers of the height-map decoder.
    """

    obs_normalizer: Any
    """rsl_rl's running normalizer of o_t (or an identity)."""

    is_recurrent: bool = True

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        hidden_dims: tuple[int, ...] | list[int] = (128, 128),
        activation: str = "elu",
        obs_normalization: bool = True,
        distribution_cfg: dict | None = None,
        proprio_group: str = "policy",
        history_group: str = "proprio_history",
        depth_group: str = "depth",
        encoding_dim: int = 32,
        depth_dim: int = 32,
        history_hidden_dims: tuple[int, ...] | list[int] = (128,),
        history_dim: int = 64,
        fusion_dim: int = 64,
        rnn_hidden_dim: int = 128,
        height_map_dim: int = 0,
        height_decoder_hidden_dims: tuple[int, ...] | list[int] = (128,),
    ) -> None:
        self._groups = (proprio_group, history_group, depth_group)
        self.encoding_dim = encoding_dim
        super().__init__(
            obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization, distribution_cfg
        )
        hist, depth = obs[history_group], obs[depth_group]
        self.history_length = int(hist.shape[1])
        self.depth_shape = tuple(int(s) for s in depth.shape[1:])
        self.depth_encoder = DepthEncoder(self.depth_shape[1], self.depth_shape[2], depth_dim)
        self.history_encoder = MLP(
            self.history_length * self.obs_dim, history_dim, list(history_hidden_dims), activation
        )
        self.fusion = nn.Sequential(nn.Linear(depth_dim + history_dim, fusion_dim), nn.ELU())
        self.rnn = RNN(fusion_dim, rnn_hidden_dim, 1, "gru")
        self.to_encoding = nn.Linear(rnn_hidden_dim, encoding_dim)
        self.last_encoding: torch.Tensor | None = None
        """[B, encoding_dim] z_S of the last forward pass (with its graph, for the Barlow Twins loss)."""
        self.last_memory: torch.Tensor | None = None
        """[B, rnn_hidden_dim] GRU output of the last forward pass (with its graph, for the height-map loss)."""
        self.height_map_decoder = (
            MLP(rnn_hidden_dim, height_map_dim, list(height_decoder_hidden_dims), activation)
            if height_map_dim > 0
            else None
        )
        self._depth_cache = HeldFrameCache()

    @property
    def depth_group(self) -> str:
        """Name of the depth image group."""
        return self._groups[2]

    # ------------------------------------------------------------------ MLPModel interface
    def _get_obs_dim(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str) -> tuple[list[str], int]:
        """The normalized 1-D group is o_t; check the history and depth groups against it."""
        proprio, history, depth = self._groups
        groups = list(obs_groups[obs_set])
        missing = [g for g in self._groups if g not in groups]
        if missing:
            raise ConfigError(
                f"the depth student needs observation groups {list(self._groups)}; {obs_set!r} lacks {missing}"
            )
        d = obs[proprio].shape[-1]
        if obs[proprio].dim() != 2 or obs[history].dim() != 3 or obs[history].shape[-1] != d:
            raise ConfigError(
                f"the student needs {proprio!r} [B, D] and {history!r} [B, L, D], got {tuple(obs[proprio].shape)} "
                f"and {tuple(obs[history].shape)}"
            )
        if obs[depth].dim() != 4 or obs[depth].shape[1] != 1:
            raise ConfigError(f"the student needs {depth!r} [B, 1, H, W], got {tuple(obs[depth].shape)}")
        return [proprio], int(d)

    def _get_latent_dim(self) -> int:
        return self.obs_dim + self.encoding_dim

    def get_latent(
        self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: HiddenState = None
    ) -> torch.Tensor:
        """[B, |o_t| + encoding_dim]: normalized o_t and z_S of one step; advances the GRU by that step.

        The student runs step by step (rollouts, rsl_rl's distillation update); padded recurrent
        batches (``masks``, PPO's recurrent mini-batches) are not supported.
        """
        if masks is not None:
            raise NotImplementedError("the depth student runs one step at a time (distillation), not padded batches")
        return self._latent(obs, self.depth_latent(obs[self._groups[2]]))

    def _latent(self, obs: TensorDict, depth_latent: torch.Tensor) -> torch.Tensor:
        """[B, |o_t| + encoding_dim] of one step from its [B, depth_dim] depth latent; advances the GRU."""
        proprio, history, _ = self._groups
        o_t = self.obs_normalizer(obs[proprio])
        hist = self.obs_normalizer(obs[history]).flatten(1)
        fused = self.fusion(torch.cat([depth_latent, self.history_encoder(hist)], dim=-1))
        memory = self.rnn(fused).squeeze(0)
        z = self.to_encoding(memory)
        self.last_memory, self.last_encoding = memory, z
        return torch.cat([o_t, z], dim=-1)

    def decode_height_map(self) -> torch.Tensor:
        """[B, height_map_dim] the height map reconstructed from the last step's GRU output (with its graph).

        Raises:
            ConfigError: the student has no decoder (``height_map_dim`` 0) or has not stepped yet.
        """
        if self.height_map_decoder is None or self.last_memory is None:
            raise ConfigError(
                "this student has no height-map decoder (height_map_dim 0) or has not stepped yet; "
                "set student.height_map_coef > 0 to build one"
            )
        return self.height_map_decoder(self.last_memory)

    def step_with_depth_latent(self, obs: TensorDict, depth_latent: torch.Tensor) -> torch.Tensor:
        """[B, A] deterministic actions of one step whose images are already encoded ([B, depth_dim])."""
        mean = self.mlp(self._latent(obs, depth_latent))
        return mean if self.distribution is None else self.distribution.deterministic_output(mean)

    def depth_latent(self, depth: torch.Tensor) -> torch.Tensor:
        """[B, 1, H, W] images -> [B, depth_dim] latents; without gradient, unchanged images reuse theirs.

        The cache (:class:`~vmts.policies.held_frames.HeldFrameCache`) is valid while the encoder's
        parameters are unchanged; with gradients on, every image is encoded.
        """
        return self._depth_cache(self.depth_encoder, depth)

    def encode(self, obs: TensorDict) -> torch.Tensor:
        """[B, encoding_dim] z_S of one step (advances the hidden state like a forward pass)."""
        self.get_latent(obs)
        return cast(torch.Tensor, self.last_encoding)  # set by get_latent

    def reset(self, dones: torch.Tensor | None = None, hidden_state: HiddenState = None) -> None:
        """Zero the GRU state of done envs (all envs without ``dones``; or set it to ``hidden_state``)."""
        self.rnn.reset(dones, hidden_state)

    def get_hidden_state(self) -> HiddenState:
        """[1, B, rnn_hidden_dim] GRU state (None before the first step)."""
        return self.rnn.hidden_state  # type: ignore[return-value]

    def detach_hidden_state(self, dones: torch.Tensor | None = None) -> None:
        """Cut the graph through the hidden state (truncated backpropagation through time)."""
        self.rnn.detach_hidden_state(dones)

    def update_normalization(self, obs: TensorDict) -> None:
        """Update the o_t normalizer from a batch of observations."""
        if self.obs_normalization:
            self.obs_normalizer.update(obs[self._groups[0]].reshape(-1, self.obs_dim))

    def as_onnx(self, verbose: bool = False) -> nn.Module:
        """The deterministic student for ONNX: (o_t, history, depth, h_in) -> (actions, h_out)."""
        return _OnnxStudent(self)

    def as_jit(self) -> nn.Module:
        """The same module (TorchScript-traceable; the hidden state is an input and an output)."""
        return _OnnxStudent(self)

    # ------------------------------------------------------------------ teacher initialization
    def init_head_from(self, teacher: MLPModel) -> None:
        """Copy the teacher's action head, action std and o_t normalizer statistics into the student.

        Raises:
            ValueError: the heads do not have the same shapes (other hidden sizes or encoding size).
        """
        mine, theirs = self.mlp.state_dict(), teacher.mlp.state_dict()
        shapes = {k: tuple(v.shape) for k, v in mine.items()}
        if shapes != {k: tuple(v.shape) for k, v in theirs.items()}:
            raise ConfigError(
                f"the teacher's action head {_shapes(theirs)} does not fit the student's {_shapes(mine)}: "
                "use the teacher's hidden dims and encoding size"
            )
        self.mlp.load_state_dict(theirs)
        if self.distribution is not None and teacher.distribution is not None:
            self.distribution.load_state_dict(teacher.distribution.state_dict())
        if self.obs_normalization and getattr(teacher, "obs_normalization", False):
            d = self.obs_dim
            for name, buf in self.obs_normalizer.named_buffers():
                src = dict(teacher.obs_normalizer.named_buffers())[name]
                buf.copy_(src[..., :d] if src.dim() > 0 and src.shape[-1] >= d else src)


class _OnnxStudent(nn.Module):
    """One deterministic step of the student with its GRU state as input and output (normalizer inside)."""

    is_recurrent: bool = True

    def __init__(self, model: DepthStudent) -> None:
        super().__init__()
        self.obs_normalizer = copy.deepcopy(model.obs_normalizer)
        self.depth_encoder = copy.deepcopy(model.depth_encoder)
        self.history_encoder = copy.deepcopy(model.history_encoder)
        self.fusion = copy.deepcopy(model.fusion)
        self.gru = copy.deepcopy(model.rnn.rnn)
        self.to_encoding = copy.deepcopy(model.to_encoding)
        self.mlp = copy.deepcopy(model.mlp)
        self.deterministic_output = deterministic_output(model)
        self.obs_dim, self.history_length, self.depth_shape = model.obs_dim, model.history_length, model.depth_shape
        self.hidden_dim = model.rnn.rnn.hidden_size

    def forward(
        self, obs: torch.Tensor, history: torch.Tensor, depth: torch.Tensor, h_in: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """[B, D] o_t, [B, L, D] history, [B, 1, H, W] depth, [1, B, Hd] state -> [B, A] actions, [1, B, Hd] state."""
        o_t = self.obs_normalizer(obs)
        hist = self.obs_normalizer(history).flatten(1)
        fused = self.fusion(torch.cat([self.depth_encoder(depth), self.history_encoder(hist)], dim=-1))
        out, h_out = self.gru(fused.unsqueeze(0), h_in)
        z = self.to_encoding(out.squeeze(0))
        return self.deterministic_output(self.mlp(torch.cat([o_t, z], dim=-1))), h_out

    def get_dummy_inputs(self) -> tuple[torch.Tensor, ...]:
        """Representative inputs for tracing (one robot, zero state)."""
        return (
            torch.zeros(1, self.obs_dim),
            torch.zeros(1, self.history_length, self.obs_dim),
            torch.zeros(1, *self.depth_shape),
            torch.zeros(1, 1, self.hidden_dim),
        )

    @property
    def input_names(self) -> list[str]:
        """ONNX input names."""
        return ["obs", "proprio_history", "depth", "h_in"]

    @property
    def output_names(self) -> list[str]:
        """ONNX output names."""
        return ["actions", "h_out"]


def _shapes(state: dict[str, torch.Tensor]) -> str:
    return "[" + ", ".join(f"{k}: {tuple(v.shape)}" for k, v in state.items()) + "]"
