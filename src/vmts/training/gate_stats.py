"""Health of a mixture-of-experts gate during training: how it routes by terrain, and how it uses its experts."""

from __future__ import annotations

import torch

from vmts.errors import ConfigError
from vmts.policies.experts import gate_entropy, routing_mutual_information
from vmts.terrain.categories import CATEGORY_MAPS


class GateStats:
    """Accumulates the gate a [N, K] of every acting step with the robots' terrain types.

    Args:
        type_names: Names of the terrain types (``TERRAIN_TYPES``).
        num_experts: K.
        categories: The category of each type that the mutual information is measured over
            (default: the paper's 4, ``CATEGORY_MAPS["paper"]``).

    Raises:
        ConfigError: ``categories`` does not give one category per type.
    """

    def __init__(
        self, type_names: tuple[str, ...], num_experts: int, categories: tuple[int, ...] = CATEGORY_MAPS["paper"]
    ) -> None:
        if len(categories) != len(type_names):
            raise ConfigError(f"categories {categories} must give one category per type of {type_names}")
        self.type_names = type_names
        self.categories = torch.tensor(categories)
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
        """The gate's figures since the last summary; then resets.

        - ``Gate/entropy``: per-sample gate entropy (nats), mean over samples;
        - ``Gate/mutual_information``: I(T; E) (nats) between the paper's 4 terrain categories
          (plane, slope, rough, stairs; ``CATEGORY_MAPS["paper"]``) and the gate's mean distribution
          (:func:`~vmts.policies.experts.routing_mutual_information`; at most log 4 = 1.39);
        - ``Gate/load/expert_<k>``: the expert's marginal load, its mean weight over all samples;
        - ``Gate/<type>/expert_<k>``: the expert's mean weight on each terrain type.
        """
        if self.samples == 0:
            return {}
        out = {"Gate/entropy": self.entropy_sum / self.samples}
        category = self.categories
        num_categories = int(category.max()) + 1
        sums = torch.zeros(num_categories, self.sums.shape[1], dtype=torch.float64).index_add_(0, category, self.sums)
        counts = torch.zeros(num_categories, dtype=torch.float64).index_add_(0, category, self.counts)
        seen = counts > 0
        share = counts[seen] / counts.sum()
        out["Gate/mutual_information"] = float(routing_mutual_information(sums[seen] / counts[seen, None], share))
        for k, w in enumerate((sums.sum(dim=0) / counts.sum()).tolist()):
            out[f"Gate/load/expert_{k}"] = w
        for i, name in enumerate(self.type_names):
            if self.counts[i] > 0:
                for k, w in enumerate((self.sums[i] / self.counts[i]).tolist()):
                    out[f"Gate/{name}/expert_{k}"] = w
        self.sums.zero_()
        self.counts.zero_()
        self.entropy_sum, self.samples = 0.0, 0
        return out
