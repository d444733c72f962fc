"""The Barlow Twins loss (Zbontar et al., ICML 2021) that aligns the student encoding with the teacher's.

Each encoding is batch-normalized per dimension without affine parameters (batch statistics, as
``BatchNorm1d(D, affine=False)`` in train mode: biased variance, eps 1e-5), the cross-correlation
C = BN(z_a)^T BN(z_b) / B is formed, and

    L_BT = sum_i (1 - C_ii)^2 + lambda * sum_i sum_{j != i} C_ij^2,   lambda = 5e-3.

The invariance term pulls each student dimension to correlate perfectly with the same teacher
dimension; the redundancy-reduction term decorrelates different dimensions. The VMTS paper prints
the off-diagonal term as (1 - C_ij)^2, which would *reward* redundancy, contradicting the redundancy
reduction it describes and the original method: this implementation uses C_ij^2, as Zbontar et al.
do. Both sums grow with the encoding size D (up to D and D(D - 1)), so the weight of L_BT against the
action loss depends on D.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from vmts.errors import ConfigError

DEFAULT_LAMBDA = 5e-3
"""Weight of the redundancy-reduction term (Zbontar et al. use 0.0051)."""


class BarlowTwinsLoss(NamedTuple):
    """The loss and its two parts (each a scalar tensor)."""

    loss: torch.Tensor
    """on_diagonal + lambda * off_diagonal."""
    on_diagonal: torch.Tensor
    """sum_i (1 - C_ii)^2 (invariance)."""
    off_diagonal: torch.Tensor
    """sum_{i != j} C_ij^2 (redundancy), before the lambda weight."""


def batch_standardize(z: torch.Tensor, eps: float = 1e-5) -> torch.Tensor:
    """[B, D] z z-scored per dimension over the batch (biased variance, as BatchNorm1d in training)."""
    mean = z.mean(dim=0, keepdim=True)
    var = z.var(dim=0, unbiased=False, keepdim=True)
    return (z - mean) / torch.sqrt(var + eps)


def cross_correlation(z_a: torch.Tensor, z_b: torch.Tensor, eps: float = 1e-5) -> torch.Tensor:
    """[D, D] C = BN(z_a)^T BN(z_b) / B of two [B, D] batches of encodings."""
    return batch_standardize(z_a, eps).T @ batch_standardize(z_b, eps) / z_a.shape[0]


def barlow_twins_loss(
    z_a: torch.Tensor, z_b: torch.Tensor, lambd: float = DEFAULT_LAMBDA, eps: float = 1e-5
) -> BarlowTwinsLoss:
    """Barlow Twins loss between two [B, D] batches of encodings of the same B states.

    Raises:
        ConfigError: the batches differ in shape, are not 2-D, or hold fewer than 2 samples (the
            batch statistics need two).
    """
    if z_a.dim() != 2 or z_a.shape != z_b.shape:
        raise ConfigError(
            f"Barlow Twins needs two [B, D] encodings of one shape, got {tuple(z_a.shape)} and {tuple(z_b.shape)}"
        )
    if z_a.shape[0] < 2:
        raise ConfigError(f"Barlow Twins needs a batch of >= 2 samples, got {z_a.shape[0]}")
    c = cross_correlation(z_a, z_b, eps)
    diag = torch.diagonal(c)
    on = torch.sum((1.0 - diag) ** 2)
    off = torch.sum(c**2) - torch.sum(diag**2)
    return BarlowTwinsLoss(on + lambd * off, on, off)
