"""Health of a mixture-of-experts gate during training: entropy and mean weights per terrain type."""

from __future__ import annotations

import torch

from vmts.policies.experts import gate_entropy


class GateStats:
    """Accumulates the gate a [N, K] of every acting step with the robots' terrain types.

    Args:
        type_names: Names of the terrain types (``TERRAIN_TYPES``).
        num_experts: K.

    """

    def __init__(self, type_names: tuple[str, ...], num_experts: int) -> None:
        self.type_names = type_names
        self.sums = torch.zeros(len(type_names), num_experts, dtype=torch.float64)
        self.counts = torch.zeros(len(type_names), dtype=torch.float64)
        self.entropy_sum, self.samples = 0.0, 0

    def add(self, gate: torch.Tensor, types: torch.Tensor) -> None:
        """Add [N, K] gate weights of robots of [N] terrain type indices."""
        g, t = gate.detach().to("cpu", torch.float64), types.to("cpu")
        self.sums.index_add_(0, t, g)
        self.counts += torch.bincount(t, minlength=len(self.type_names)).to(torch.float64)
        self.entropy_sum += float(gate_entropy(g).sum())
        self.samples += g.shape[0]

    def summary(self) -> dict[str, float]:
        """``Gate/entropy`` (nats, mean over samples) and ``Gate/<type>/expert_<k>`` (mean weight); then resets."""
        if self.samples == 0:
            return {}
        out = {"Gate/entropy": self.entropy_sum / self.samples}
        for i, name in enumerate(self.type_names):
            if self.counts[i] > 0:
                for k, w in enumerate((self.sums[i] / self.counts[i]).tolist()):
                    out[f"Gate/{name}/expert_{k}"] = w
        self.sums.zero_()
        self.counts.zero_()
        self.entropy_sum, self.samples = 0.0, 0
        return out
