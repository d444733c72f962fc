"""PPO mini-batches in blocks of consecutive steps of one env: the steps that show the same camera frame.

rsl_rl's feed-forward PPO shuffles single transitions into its mini-batches. An actor with a depth
CNN (PIE) then encodes every stored image in every mini-batch, although the camera holds each frame
for ``update_period_steps`` policy steps. Shuffling *blocks* (the consecutive steps of one env that
hold one frame) keeps those steps next to each other in a mini-batch, so the actor encodes each
frame once (:func:`~vmts.policies.held_frames.encode_held_frames` on the flat batch): the CNN
work of an update drops by about the camera period.

Every transition still enters exactly one mini-batch per epoch and the blocks come in a uniformly
random order, so a mini-batch's gradient is an unbiased estimate of the full batch's up to the edges
of the mini-batches (blocks of about 5 steps in mini-batches of thousands); its variance grows a
little (a mini-batch holds fewer, longer pieces of trajectory, as recurrent PPO's mini-batches of
whole trajectories do). With a block at every step this is rsl_rl's shuffle. As in rsl_rl, one
order serves all epochs, and the remainder of the batch that does not fill a mini-batch is left out.
"""

from __future__ import annotations

from collections.abc import Generator

import torch
from rsl_rl.storage import RolloutStorage

from vmts.algorithms.mini_batches import ordered_mini_batches
from vmts.errors import ConfigError
from vmts.policies.held_frames import frame_starts

__all__ = ["block_order", "fixed_block_starts", "frame_block_mini_batches", "frame_starts"]


def block_order(block_starts: torch.Tensor) -> torch.Tensor:
    """A random order of the [T * N] flattened transitions (index t * N + n), in whole blocks.

    Args:
        block_starts: [T, N] bool, True where a block of env n begins (row 0 always begins one).

    Returns:
        [T * N] long tensor, a permutation of 0 .. T * N - 1: the blocks in a uniformly random order,
        each block's steps in time order.
    """
    t, n = block_starts.shape
    starts = block_starts.clone()
    starts[0] = True
    local = starts.long().cumsum(dim=0) - 1  # [T, N] block index within its env, < T
    block = local + t * torch.arange(n, device=starts.device)[None, :]
    rank = torch.randperm(t * n, device=starts.device)
    key = rank[block] * t + torch.arange(t, device=starts.device)[:, None]  # unique per transition
    return torch.argsort(key.flatten())


def fixed_block_starts(num_steps: int, num_envs: int, block_steps: int) -> torch.Tensor:
    """[T, N] starts of blocks of ``block_steps`` steps (the last one shorter when it does not divide T)."""
    if isinstance(block_steps, bool) or not isinstance(block_steps, int) or block_steps < 1:
        raise ConfigError(f"block_steps must be an integer >= 1, got {block_steps!r}")
    return (torch.arange(num_steps) % block_steps == 0)[:, None].expand(num_steps, num_envs)


def frame_block_mini_batches(
    storage: RolloutStorage, num_mini_batches: int, num_epochs: int = 8, *, frame_group: str
) -> Generator[RolloutStorage.Batch, None, None]:
    """rsl_rl's ``mini_batch_generator`` with transitions shuffled in blocks of one frame of ``frame_group``."""
    if storage.training_type != "rl":
        raise ConfigError("frame-block mini-batches are only for reinforcement learning storage")
    order = block_order(frame_starts(storage.observations[frame_group]))
    return ordered_mini_batches(storage, num_mini_batches, num_epochs, order=order)
