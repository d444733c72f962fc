"""The deterministic action of a stochastic rsl_rl model, for export and evaluation."""

from __future__ import annotations

from rsl_rl.models import MLPModel
from torch import nn


def deterministic_output(model: MLPModel) -> nn.Module:
    """The module that maps the model's head output to its mean action (rsl_rl's distribution's own).

    Raises:
        ValueError: a model without a distribution (a deterministic one has nothing to strip).
    """
    distribution = model.distribution
    if distribution is None:
        raise ValueError(f"{type(model).__name__} has no action distribution to take the mean of")
    return distribution.as_deterministic_output_module()
