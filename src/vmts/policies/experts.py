"""The terrain-gated mixture of experts of the VMTS teacher (paper Sec. II "Mixture of Experts").

The paper: ``a_1..a_4 = Softmax(W(g(s_t, t_p)))``, g a three-layer fully connected network of the
teacher input s_t and the terrain category t_p, W "the attention", and the teacher encoding is the
experts' encodings weighted by a. It does not say what the attention attends over. The reading
here, after CMTA (Lan et al. 2023, the paper's "lan2024contrastive", whose gate is a softmax over
experts of a task embedding): the query is g(s_t, t_p), the keys and values are one learned token
per expert, and multi-head attention's output is mapped to one logit per expert, then Softmax.
To these logits the gate adds a *category prior*, a learned linear map of the one-hot t_p to one
logit per expert: CMTA's own task-embedding gate, kept beside the paper's attention of (s_t, t_p).
It is initialized at random (N(0, ``category_prior_std``^2)), so each category starts with experts
of its own preference. Why it is there, measured on the gate
alone under the routing terms below (``docs/mixture_of_experts.md``): without it the gate's
output at initialization hardly depends on t_p, the mutual information between category and
gate is then flat (second order) around its starting point, and no routing term moves it.
Every expert is an MLP of s_t; z_T = sum_i a_i z_i. The gate and the experts form one
deterministic encoder, so the policy stays a single Gaussian whose mean reads [o_t, z_T] (as every
public locomotion MoE does): PPO's log-probability, entropy and KL stay exact.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from rsl_rl.modules import MLP
from rsl_rl.utils import resolve_nn_activation
from torch import nn

from vmts.errors import ConfigError


class ExpertLinear(nn.Module):
    """K independent linear layers at once, samples first: [B, in] (shared) or [B, K, in] -> [B, K, out].

    The weights are ``[K, in, out]`` and the biases ``[K, out]`` (expert k's layer is
    ``x @ weight[k] + bias[k]``). A shared input is one [B, in] x [in, K out] product; the last
    layer of a mixture can also take the gate (:meth:`mixed`) and return the mixed output directly.
    """

    def __init__(self, num_experts: int, in_dim: int, out_dim: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(num_experts, in_dim, out_dim))
        self.bias = nn.Parameter(torch.empty(num_experts, out_dim))
        bound = 1.0 / math.sqrt(in_dim)  # nn.Linear's default initialisation, per expert
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """[B, in] (one input for all experts: a single matmul) or [B, K, in] -> [B, K, out]."""
        k, i, o = self.weight.shape
        if x.dim() == 2:
            y = torch.addmm(self.bias.reshape(k * o), x, self.weight.permute(1, 0, 2).reshape(i, k * o))
            return y.view(x.shape[0], k, o)
        return torch.baddbmm(self.bias[:, None, :], x.transpose(0, 1), self.weight).transpose(0, 1)

    def mixed(self, x: torch.Tensor, gate: torch.Tensor) -> torch.Tensor:
        """sum_k gate[:, k] (x[:, k] @ weight[k] + bias[k]): [B, K, in] and [B, K] -> [B, out].

        The same sum as mixing the layer's [B, K, out] outputs, as one [B, K in] x [K in, out] product.
        """
        k, i, o = self.weight.shape
        weighted = (x * gate[:, :, None]).reshape(x.shape[0], k * i)
        return torch.addmm(gate @ self.bias, weighted, self.weight.reshape(k * i, o))


class ExpertAttention(nn.Module):
    """Multi-head attention of one query per sample over K learned expert tokens (keys = values).

    The math of ``nn.MultiheadAttention`` (scaled dot-product per head, output projection) for a
    single query and a key/value sequence that is the same for every sample. Because the keys and
    values do not depend on the sample, every per-sample step is a matrix product with a matrix
    built once per call from the parameters: the scores of all heads are ``query @ A + a`` with A
    = W_q^T blockdiag_h(K_h^T) / sqrt(d) ([E, H K]), and the output is ``softmax_h(scores) @ C + c``
    with C = blockdiag_h(V_h) W_o^T ([H K, E]). Two [B, E] x [E, H K]-sized products per sample
    instead of four projections and two einsums (``benchmarks/update_cost.py`` measures the gain).
    """

    def __init__(self, embed_dim: int, num_heads: int, num_tokens: int) -> None:
        super().__init__()
        if embed_dim % num_heads != 0:
            raise ConfigError(f"embed_dim {embed_dim} must be a multiple of num_heads {num_heads}")
        self.num_heads, self.head_dim = num_heads, embed_dim // num_heads
        self.tokens = nn.Parameter(torch.randn(num_tokens, embed_dim) / math.sqrt(embed_dim))
        self.q_proj = nn.Linear(embed_dim, embed_dim)
        self.k_proj = nn.Linear(embed_dim, embed_dim)
        self.v_proj = nn.Linear(embed_dim, embed_dim)
        self.out_proj = nn.Linear(embed_dim, embed_dim)
        self.register_buffer("head_mask", torch.eye(num_heads), persistent=False)

    def _block_diagonal(self, x: torch.Tensor) -> torch.Tensor:
        """[K, H, d] per-head blocks -> [H d, H K]: block h holds x[:, h, :]^T, zeros elsewhere."""
        k, h, d = x.shape
        mask = self.head_mask  # a buffer: [H, H] identity
        blocks = x.permute(1, 2, 0)[:, :, None, :] * mask[:, None, :, None]  # ty: ignore[not-subscriptable]
        return blocks.reshape(h * d, h * k)

    def forward(self, query: torch.Tensor) -> torch.Tensor:
        """[B, E] queries -> [B, E] attention outputs."""
        h, d = self.num_heads, self.head_dim
        k = self.k_proj(self.tokens).view(-1, h, d)  # [K, H, d]
        v = self.v_proj(self.tokens).view(-1, h, d)
        keys = self._block_diagonal(k) / math.sqrt(d)  # [E, H K]
        a = self.q_proj.weight.T @ keys  # [E, H K]
        scores = torch.addmm(self.q_proj.bias @ keys, query, a)  # [B, H K]
        p = torch.softmax(scores.view(query.shape[0], h, -1), dim=-1).view(query.shape[0], -1)
        c = self._block_diagonal(v).T @ self.out_proj.weight.T  # [H K, E]
        return torch.addmm(self.out_proj.bias, p, c)


class MixtureOfExperts(nn.Module):
    """K expert encoders of s_t mixed by an attention gate of (s_t, t_p).

    Args:
        input_dim: Size of s_t.
        category_dim: Size of the one-hot terrain category t_p.
        encoding_dim: Size of each expert's encoding and of z_T.
        num_experts: K (paper: 4).
        expert_hidden_dims: Hidden layers of each expert MLP.
        gate_hidden_dims: Hidden layers of g (two hidden layers = the paper's three layers).
        gate_dim: Output size of g, the attention's embedding size.
        num_heads: Heads of the multi-head attention (must divide ``gate_dim``).
        activation: Activation of experts and g.
        category_prior_std: Standard deviation of the initial category prior (0 = no prior, the gate
            is the paper's attention alone).

    """

    def __init__(
        self,
        input_dim: int,
        category_dim: int,
        encoding_dim: int = 32,
        num_experts: int = 4,
        expert_hidden_dims: tuple[int, ...] = (64,),
        gate_hidden_dims: tuple[int, ...] = (128, 64),
        gate_dim: int = 32,
        num_heads: int = 4,
        activation: str = "elu",
        category_prior_std: float = 0.0,
    ) -> None:
        super().__init__()
        if num_experts < 1:
            raise ConfigError(f"num_experts must be >= 1, got {num_experts}")
        if gate_dim % num_heads != 0:
            raise ConfigError(f"gate_dim {gate_dim} must be a multiple of num_heads {num_heads}")
        self.num_experts = num_experts
        dims = [input_dim, *expert_hidden_dims, encoding_dim]
        layers: list[nn.Module] = []
        for k, (a, b) in enumerate(zip(dims[:-1], dims[1:], strict=True)):
            layers.append(ExpertLinear(num_experts, a, b))
            if k < len(dims) - 2:
                layers.append(resolve_nn_activation(activation))
        self.experts = nn.Sequential(*layers)
        self._last_layer = len(layers) - 1
        self.gate_mlp = MLP(input_dim + category_dim, gate_dim, list(gate_hidden_dims), activation)
        self.attention = ExpertAttention(gate_dim, num_heads, num_experts)
        self.gate_logits = nn.Linear(gate_dim, num_experts)
        self.category_prior: nn.Linear | None = None
        if category_prior_std > 0:
            self.category_prior = nn.Linear(category_dim, num_experts, bias=False)
            nn.init.normal_(self.category_prior.weight, std=category_prior_std)

    def gate(self, s: torch.Tensor, t: torch.Tensor, category: torch.Tensor | None = None) -> torch.Tensor:
        """[B, K] expert weights a (rows sum to 1) of [B, D] s_t and [B, C] t_p.

        ``category``: the [B, C] one-hot t_p that the category prior reads (default ``t``; the teacher
        feeds g its normalized t_p and the prior the one-hot itself).
        """
        query = self.gate_mlp(torch.cat([s, t], dim=-1))  # [B, E]
        logits = self.gate_logits(self.attention(query))
        if self.category_prior is not None:
            logits = logits + self.category_prior(t if category is None else category)
        return torch.softmax(logits, dim=-1)

    def forward(
        self, s: torch.Tensor, t: torch.Tensor, category: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """z_T [B, encoding_dim] and the gate a [B, K] of s_t [B, D] and t_p [B, C] (``category``: see :meth:`gate`)."""
        a = self.gate(s, t, category)
        h = s
        for i, layer in enumerate(self.experts):  # every layer but the last: [B, K, hidden] after the first
            if i < self._last_layer:
                h = layer(h)
        if h.dim() == 2:  # no hidden layer: every expert reads s_t itself
            h = h[:, None].expand(-1, a.shape[1], -1)
        # the experts' output layer (an ExpertLinear) mixed by the gate; no cast: TorchScript compiles this
        return self.experts[-1].mixed(h, a), a  # ty: ignore[not-callable]

    def expert_encodings(self, s: torch.Tensor) -> torch.Tensor:
        """[B, K, encoding_dim] every expert's own encoding z_k of s_t [B, D] (z_T = sum_k a_k z_k)."""
        return self.experts(s)


def load_balance_loss(gate: torch.Tensor) -> torch.Tensor:
    """mean_i (u_i - 1/K)^2 of the batch's mean gate usage u = mean_b a_b (0 when usage is uniform).

    The importance term of Switch/GShard-style balancing, as the field's MoE locomotion policies use
    it against collapsed gates: it evens the experts' *overall* use, so each sample may still pick its
    expert (specialization by terrain stays possible). For a gate collapsed on one expert it is (1 - 1/K) / K.
    """
    usage = gate.mean(dim=0)
    return torch.mean((usage - 1.0 / gate.shape[-1]) ** 2)


def gate_entropy(gate: torch.Tensor) -> torch.Tensor:
    """[B] entropy (nats) of each sample's gate: log K for a uniform gate, 0 for a one-hot one."""
    return -(gate * torch.log(torch.clamp(gate, min=1e-12))).sum(dim=-1)


def routing_mutual_information(gate_given_category: torch.Tensor, category_share: torch.Tensor) -> torch.Tensor:
    """I(T; E) = H(E) - H(E | T) (nats) between the terrain category T and the expert E a gate routes to.

    E is read as the gate's mean distribution: p(e | t) is the mean gate weight of expert e over the
    samples of category t, p(e) = sum_t p(t) p(e | t) the experts' marginal load. 0 when every
    category gets the same mixture; log K when each of K equally frequent categories has an expert
    of its own.

    Args:
        gate_given_category: [C, K] mean gate of each category (rows sum to 1).
        category_share: [C] p(t), the share of samples of each category (sums to 1).
    """
    load = category_share @ gate_given_category  # [K]
    return gate_entropy(load) - (category_share * gate_entropy(gate_given_category)).sum()


def batch_routing_information(gate: torch.Tensor, category: torch.Tensor) -> torch.Tensor:
    """The batch's I(T; E) (nats, differentiable in ``gate``), from its per-category mean gates.

    It is :func:`routing_mutual_information` of the batch's mean gate per category and category shares.

    As a loss term (maximized) it is the mutual-information loss of multi-task mixtures of experts
    (Mod-Squad, Chen et al. 2023): each category's samples are pushed towards experts of their own
    (low H(E | T)) while the experts' overall load stays spread (high H(E)).

    Args:
        gate: [B, K] gate weights (rows sum to 1).
        category: [B, C] one-hot categories of the samples.
    """
    count = category.sum(dim=0)  # [C]
    seen = count > 0
    per_category = (category.transpose(0, 1) @ gate)[seen] / count[seen, None]
    return routing_mutual_information(per_category, count[seen] / count.sum())


class AddAuxiliaryLoss(torch.autograd.Function):
    """Identity on ``x`` whose backward also back-propagates the scalar ``aux`` (with gradient 1).

    rsl_rl's PPO builds its loss from the policy's outputs only; passing the encoding through this
    function adds d(aux)/d(parameters) to every gradient that flows through the encoding, which is
    the same as adding ``aux`` to PPO's loss, without a fork of PPO.
    """

    @staticmethod
    def forward(ctx: torch.autograd.function.FunctionCtx, x: torch.Tensor, aux: torch.Tensor) -> torch.Tensor:  # noqa: D102
        ctx.save_for_backward(aux)
        return x.view_as(x)

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:  # noqa: D102  # ty: ignore[incompatible-method-override]
        # (one gradient per output, as torch's autograd documents it, where its stub says *grad_outputs)
        (aux,) = ctx.saved_tensors
        return grad, torch.ones_like(aux)
