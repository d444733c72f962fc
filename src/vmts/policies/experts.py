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

import torch
from rsl_rl.modules import MLP
from rsl_rl.utils import resolve_nn_activation
from torch import nn


class ExpertLinear(nn.Module):
    """K independent linear layers at once, experts first: [B, in] (shared) or [K, B, in] -> [K, B, out]."""

    def __init__(self, num_experts: int, in_dim: int, out_dim: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(num_experts, in_dim, out_dim))
        self.bias = nn.Parameter(torch.empty(num_experts, out_dim))
        bound = 1.0 / math.sqrt(in_dim)  # nn.Linear's default initialisation, per expert
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """[B, in] (one input for all experts: a single matmul) or [K, B, in] -> [K, B, out]."""
        k, i, o = self.weight.shape
        if x.dim() == 2:
            y = x @ self.weight.permute(1, 0, 2).reshape(i, k * o)  # [B, K * out]
            return y.view(x.shape[0], k, o).transpose(0, 1) + self.bias[:, None, :]
        return torch.baddbmm(self.bias[:, None, :], x, self.weight)


class ExpertAttention(nn.Module):
    """Multi-head attention of one query per sample over K learned expert tokens (keys = values).

    The math of ``nn.MultiheadAttention`` (scaled dot-product per head, output projection) for a
    single query and a key/value sequence that is the same for every sample, written out so the
    tokens' projections are computed once per batch instead of once per sample (4x faster here).
    """

    def __init__(self, embed_dim: int, num_heads: int, num_tokens: int) -> None:
        super().__init__()
        if embed_dim % num_heads != 0:
            raise ValueError(f"embed_dim {embed_dim} must be a multiple of num_heads {num_heads}")
        self.num_heads, self.head_dim = num_heads, embed_dim // num_heads
        self.tokens = nn.Parameter(torch.randn(num_tokens, embed_dim) / math.sqrt(embed_dim))
        self.q_proj = nn.Linear(embed_dim, embed_dim)
        self.k_proj = nn.Linear(embed_dim, embed_dim)
        self.v_proj = nn.Linear(embed_dim, embed_dim)
        self.out_proj = nn.Linear(embed_dim, embed_dim)

    def forward(self, query: torch.Tensor) -> torch.Tensor:
        """[B, E] queries -> [B, E] attention outputs."""
        h, d = self.num_heads, self.head_dim
        q = self.q_proj(query).view(-1, h, d)  # [B, H, d]
        k = self.k_proj(self.tokens).view(-1, h, d)  # [K, H, d]
        v = self.v_proj(self.tokens).view(-1, h, d)
        scores = torch.einsum("bhd,khd->bhk", q, k) / math.sqrt(d)
        out = torch.einsum("bhk,khd->bhd", torch.softmax(scores, dim=-1), v)
        return self.out_proj(out.reshape(query.shape[0], h * d))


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
            raise ValueError(f"num_experts must be >= 1, got {num_experts}")
        if gate_dim % num_heads != 0:
            raise ValueError(f"gate_dim {gate_dim} must be a multiple of num_heads {num_heads}")
        self.num_experts = num_experts
        dims = [input_dim, *expert_hidden_dims, encoding_dim]
        layers: list[nn.Module] = []
        for k, (a, b) in enumerate(zip(dims[:-1], dims[1:], strict=True)):
            layers.append(ExpertLinear(num_experts, a, b))
            if k < len(dims) - 2:
                layers.append(resolve_nn_activation(activation))
        self.experts = nn.Sequential(*layers)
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
        z = self.experts(s)  # [K, B, encoding_dim]
        return torch.einsum("bk,kbe->be", a, z), a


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
    def backward(ctx: torch.autograd.function.FunctionCtx, grad: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:  # noqa: D102
        (aux,) = ctx.saved_tensors
        return grad, torch.ones_like(aux)
