"""The privileged teachers: an encoder of the privileged input to z_T, and an action head on [o_t, z_T].

Both teachers read the observation groups their method names (``vmts.training.methods``), all
normalized together by rsl_rl's running normalizer, and differ only in their encoder:

- :class:`MoETeacher` (VMTS): s_t = <o_t, o_p, m_t> through the terrain-gated mixture of experts
  (:class:`~vmts.policies.experts.MixtureOfExperts`), gate input (s_t, t_p);
- :class:`TSTeacher` (the paper's TS and "w/o MoE" teacher, extreme-parkour's phase 1): one MLP of
  (o_p, m_t) to a z_T of the same size.

The action head is rsl_rl's MLP and Gaussian of ``MLPModel`` on [o_t, z_T]; the encoding z_T of
any observation batch is ``encode(obs)`` (the next phase aligns the student's encoding with it).
"""

from __future__ import annotations

import copy
from typing import Any

import torch
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP
from tensordict import TensorDict
from torch import nn

from vmts.errors import ConfigError
from vmts.policies.deterministic import deterministic_output
from vmts.policies.experts import AddAuxiliaryLoss, MixtureOfExperts, batch_routing_information, load_balance_loss


class _GroupSelect(nn.Module):
    """Picks the columns of some observation groups out of the normalized concatenation of all.

    Groups that lie side by side in the concatenation are a slice (a view: no copy forward, no
    scatter backward); others are gathered by index.
    """

    def __init__(self, sizes: dict[str, int], groups: list[str]) -> None:
        super().__init__()
        starts, at = {}, 0
        for name, size in sizes.items():
            starts[name] = at
            at += size
        idx = [i for g in groups for i in range(starts[g], starts[g] + sizes[g])]
        self.register_buffer("index", torch.tensor(idx, dtype=torch.long), persistent=False)
        self.dim = len(idx)
        self.start = idx[0] if idx else 0
        self.contiguous = idx == list(range(self.start, self.start + self.dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """[B, D_all] -> [B, D_selected]."""
        if self.contiguous:
            return x.narrow(-1, self.start, self.dim)
        return x.index_select(-1, self.index)  # ty: ignore[invalid-argument-type]  (a buffer; TorchScript reads no class annotations here)


class _MLPEncoder(nn.Module):
    """z_T = MLP(selected groups); no gate. Encoders take the normalized and the raw concatenation."""

    def __init__(self, select: _GroupSelect, hidden_dims: tuple[int, ...], encoding_dim: int, activation: str) -> None:
        super().__init__()
        self.select = select
        self.mlp = MLP(select.dim, encoding_dim, list(hidden_dims), activation)

    def forward(self, x: torch.Tensor, raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        return self.mlp(self.select(x)), None


class _MoEEncoder(nn.Module):
    """z_T, a = MixtureOfExperts(s_t, t_p): g reads the normalized t_p, the category prior its one-hot."""

    def __init__(self, state: _GroupSelect, category: _GroupSelect, moe: MixtureOfExperts) -> None:
        super().__init__()
        self.state, self.category, self.moe = state, category, moe

    def forward(self, x: torch.Tensor, raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        return self.moe(self.state(x), self.category(x), self.category(raw))


class PrivilegedTeacher(MLPModel):
    """Gaussian actor on [o_t, z_T], z_T an encoding of the privileged groups (subclasses pick the encoder).

    Args:
        obs: Observation groups (their sizes are read here).
        obs_groups: rsl_rl's map of observation sets to groups.
        obs_set: This model's set ("actor" or "teacher").
        output_dim: Number of actions.
        hidden_dims: Hidden layers of the action head.
        activation: Activation everywhere.
        obs_normalization: Running mean/std normalization of all input groups.
        distribution_cfg: rsl_rl distribution of the actions (a Gaussian).
        proprio_group: The group o_t that the action head reads beside z_T.
        encoding_dim: Size of z_T.

    """

    encoder: Any
    """Privileged groups -> z_T (built by the subclass's ``_build_encoder``; the MoE's also reads the category)."""
    obs_normalizer: nn.Module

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
        encoding_dim: int = 32,
    ) -> None:
        groups = list(obs_groups[obs_set])
        if proprio_group not in groups:
            raise ConfigError(f"the teacher's proprio group {proprio_group!r} is not among its groups {groups}")
        self._sizes = {g: int(obs[g].shape[-1]) for g in groups}
        self._latent_dim = self._sizes[proprio_group] + encoding_dim
        super().__init__(
            obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization, distribution_cfg
        )
        self.encoding_dim = encoding_dim
        self.proprio = _GroupSelect(self._sizes, [proprio_group])
        self.encoder = self._build_encoder(self._sizes, groups, proprio_group, activation)

    # ------------------------------------------------------------------ subclass hooks
    def _build_encoder(
        self, sizes: dict[str, int], groups: list[str], proprio_group: str, activation: str
    ) -> nn.Module:
        raise NotImplementedError

    def _encode(self, x: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        """[B, encoding_dim] z_T of the normalized [B, D] ``x`` and the raw [B, D] ``raw`` concatenation."""
        z, _ = self.encoder(x, raw)
        return z

    # ------------------------------------------------------------------ MLPModel interface
    def _get_latent_dim(self) -> int:
        return self._latent_dim

    def get_latent(
        self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: object = None
    ) -> torch.Tensor:
        """[B, |o_t| + encoding_dim]: normalized o_t and z_T."""
        raw = torch.cat([obs[g] for g in self.obs_groups], dim=-1)
        x = self.obs_normalizer(raw)
        return torch.cat([self.proprio(x), self._encode(x, raw)], dim=-1)

    def encode(self, obs: TensorDict) -> torch.Tensor:
        """[B, encoding_dim] the teacher encoding z_T of a batch of observations."""
        raw = torch.cat([obs[g] for g in self.obs_groups], dim=-1)
        return self._encode(self.obs_normalizer(raw), raw)

    def as_jit(self) -> nn.Module:
        """TorchScript-friendly deterministic actor on the concatenated groups (normalizer inside)."""
        return _ExportTeacher(self)

    def as_onnx(self, verbose: bool) -> nn.Module:
        """ONNX-exportable deterministic actor on the concatenated groups (normalizer inside)."""
        return _ExportTeacher(self)


class TSTeacher(PrivilegedTeacher):
    """The plain teacher: z_T = MLP(o_p, m_t) (extreme-parkour's phase-1 encoder).

    Args:
        encoder_hidden_dims: Hidden layers of the encoder MLP.
        **kwargs: See :class:`PrivilegedTeacher`.

    """

    def __init__(self, *args: Any, encoder_hidden_dims: tuple[int, ...] | list[int] = (128,), **kwargs: Any) -> None:
        self._encoder_hidden_dims = tuple(encoder_hidden_dims)
        super().__init__(*args, **kwargs)

    def _build_encoder(
        self, sizes: dict[str, int], groups: list[str], proprio_group: str, activation: str
    ) -> nn.Module:
        select = _GroupSelect(sizes, [g for g in groups if g != proprio_group])
        return _MLPEncoder(select, self._encoder_hidden_dims, self._latent_dim - sizes[proprio_group], activation)


class MoETeacher(PrivilegedTeacher):
    """The VMTS teacher: z_T from a terrain-gated mixture of experts of s_t (see ``vmts.policies.experts``).

    Args:
        category_group: The one-hot terrain category group t_p (gate input only, not an expert input).
        num_experts: K (paper: 4).
        expert_hidden_dims: Hidden layers of each expert.
        gate_hidden_dims: Hidden layers of the gate network g.
        gate_dim: Output size of g (the attention's embedding).
        num_heads: Attention heads.
        load_balance_coef: Weight of :func:`~vmts.policies.experts.load_balance_loss` added to PPO's
            loss while training (0 = off).
        routing_coef: Weight of the batch's mutual information between the terrain category and the
            gate (:func:`~vmts.policies.experts.batch_routing_information`), subtracted from PPO's loss
            while training, so the gate is pushed to route each category to experts of its own (0 = off).
        category_prior_std: Initial spread of the gate's category prior (0 = none; see
            :class:`~vmts.policies.experts.MixtureOfExperts`).
        **kwargs: See :class:`PrivilegedTeacher`.

    """

    def __init__(
        self,
        *args: Any,
        category_group: str = "terrain_type",
        num_experts: int = 4,
        expert_hidden_dims: tuple[int, ...] | list[int] = (64,),
        gate_hidden_dims: tuple[int, ...] | list[int] = (128, 64),
        gate_dim: int = 32,
        num_heads: int = 4,
        load_balance_coef: float = 0.0,
        routing_coef: float = 0.0,
        category_prior_std: float = 0.0,
        **kwargs: Any,
    ) -> None:
        self._moe_args: dict[str, Any] = dict(
            category_group=category_group,
            num_experts=num_experts,
            expert_hidden_dims=tuple(expert_hidden_dims),
            gate_hidden_dims=tuple(gate_hidden_dims),
            gate_dim=gate_dim,
            num_heads=num_heads,
            category_prior_std=category_prior_std,
        )
        super().__init__(*args, **kwargs)
        self.load_balance_coef = float(load_balance_coef)
        self.routing_coef = float(routing_coef)
        self.last_gate: torch.Tensor | None = None
        """[B, K] gate of the last forward pass (detached), for logging."""
        self.last_balance_loss: torch.Tensor | None = None
        """Load-balancing loss of the last training forward pass (detached)."""
        self.last_routing_information: torch.Tensor | None = None
        """The batch's I(T; E) of the last training forward pass with ``routing_coef`` > 0 (detached, nats)."""

    def _build_encoder(
        self, sizes: dict[str, int], groups: list[str], proprio_group: str, activation: str
    ) -> nn.Module:
        a = self._moe_args
        if a["category_group"] not in groups:
            raise ConfigError(
                f"the MoE teacher's category group {a['category_group']!r} is not among its groups {groups}"
            )
        state = _GroupSelect(sizes, [g for g in groups if g != a["category_group"]])
        category = _GroupSelect(sizes, [a["category_group"]])
        moe = MixtureOfExperts(
            state.dim,
            category.dim,
            encoding_dim=self._latent_dim - sizes[proprio_group],
            num_experts=a["num_experts"],
            expert_hidden_dims=a["expert_hidden_dims"],
            gate_hidden_dims=a["gate_hidden_dims"],
            gate_dim=a["gate_dim"],
            num_heads=a["num_heads"],
            activation=activation,
            category_prior_std=a["category_prior_std"],
        )
        return _MoEEncoder(state, category, moe)

    def _encode(self, x: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        z, gate = self.encoder(x, raw)
        self.last_gate = gate.detach()
        if self.training and torch.is_grad_enabled():
            terms = []
            if self.load_balance_coef > 0:
                terms.append(self.load_balance_coef * load_balance_loss(gate))
                self.last_balance_loss = terms[-1].detach()
            if self.routing_coef > 0:
                info = batch_routing_information(gate, self.encoder.category(raw))
                self.last_routing_information = info.detach()
                terms.append(-self.routing_coef * info)
            if terms:
                z = AddAuxiliaryLoss.apply(z, sum(terms))
        return z

    @property
    def num_experts(self) -> int:
        """K."""
        return int(self._moe_args["num_experts"])

    def gate(self, obs: TensorDict) -> torch.Tensor:
        """[B, K] expert weights of a batch of observations."""
        raw = torch.cat([obs[g] for g in self.obs_groups], dim=-1)
        return self.encoder(self.obs_normalizer(raw), raw)[1]


class _ExportTeacher(nn.Module):
    """Deterministic teacher on the concatenated observation groups: normalizer, encoder, head."""

    is_recurrent: bool = False

    def __init__(self, model: PrivilegedTeacher) -> None:
        super().__init__()
        self.obs_normalizer = copy.deepcopy(model.obs_normalizer)
        self.proprio = copy.deepcopy(model.proprio)
        self.encoder = copy.deepcopy(model.encoder)
        self.mlp = copy.deepcopy(model.mlp)
        self.deterministic_output = deterministic_output(model)
        self.input_size = model.obs_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """[B, D] concatenated groups -> [B, A] mean actions."""
        normalized = self.obs_normalizer(x)
        z, _ = self.encoder(normalized, x)
        return self.deterministic_output(self.mlp(torch.cat([self.proprio(normalized), z], dim=-1)))

    @torch.jit.export
    def reset(self) -> None:
        """No recurrent state."""

    def get_dummy_inputs(self) -> tuple[torch.Tensor]:
        """Representative input for tracing."""
        return (torch.zeros(1, self.input_size),)

    @property
    def input_names(self) -> list[str]:
        """ONNX input names."""
        return ["obs"]

    @property
    def output_names(self) -> list[str]:
        """ONNX output names."""
        return ["actions"]
