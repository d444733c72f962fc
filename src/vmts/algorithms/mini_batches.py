"""PPO's shuffled mini-batches, gathered once per update instead of once per mini-batch.

rsl_rl's feed-forward ``mini_batch_generator`` draws one random order of the T x N stored
transitions for the whole update (every epoch reuses it) and then, for each of the
epochs x mini-batches steps, gathers its rows of every stored tensor (each observation group,
actions, values, returns, advantages, log-probabilities, distribution parameters): 20 gathers of a
quarter of the rollout with the field's 5 epochs of 4 mini-batches. Here the rows are gathered
into that order once, and each mini-batch is a contiguous slice (a view) of the gathered buffers:
the same mini-batches in the same order as rsl_rl's, from the same ``torch.randperm`` draw, for a
fifth of the copying (measured in ``benchmarks/training_loop.py``).
"""

from __future__ import annotations

from collections.abc import Generator
from typing import cast

import torch
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict

from vmts.errors import ConfigError


def ordered_mini_batches(
    storage: RolloutStorage, num_mini_batches: int, num_epochs: int = 8, *, order: torch.Tensor | None = None
) -> Generator[RolloutStorage.Batch, None, None]:
    """rsl_rl's ``mini_batch_generator`` (same batches for the same random state), gathered once.

    Args:
        storage: A filled reinforcement-learning rollout storage.
        num_mini_batches: Mini-batches per epoch; the remainder of the T * N transitions that does
            not fill one is left out, as in rsl_rl.
        num_epochs: Passes over the mini-batches (one order serves all, as in rsl_rl).
        order: [T * N] permutation of the flattened transitions (index t * N + n); None draws
            rsl_rl's ``torch.randperm`` of the transitions that fill the mini-batches.

    Raises:
        ConfigError: the storage is not a reinforcement-learning storage, or ``order`` is shorter
            than the mini-batches need.
    """
    if storage.training_type != "rl":
        raise ConfigError("PPO mini-batches are only for reinforcement learning storage")
    mini_batch_size = (storage.num_transitions_per_env * storage.num_envs) // num_mini_batches
    used = num_mini_batches * mini_batch_size
    if order is None:
        order = torch.randperm(used, requires_grad=False, device=storage.device)
    elif order.numel() < used:
        raise ConfigError(f"order has {order.numel()} transitions, the mini-batches need {used}")
    order = order[:used]

    def gather(x: torch.Tensor) -> torch.Tensor:
        return x.flatten(0, 1).index_select(0, order)

    observations = storage.observations.apply(gather, batch_size=[used])
    actions = gather(storage.actions)
    values = gather(storage.values)
    returns = gather(storage.returns)
    log_prob = gather(storage.actions_log_prob)
    advantages = gather(storage.advantages)
    params = tuple(gather(p) for p in storage.distribution_params or ())
    for _ in range(num_epochs):
        for i in range(num_mini_batches):
            s = slice(i * mini_batch_size, (i + 1) * mini_batch_size)
            yield RolloutStorage.Batch(
                observations=cast(TensorDict, observations)[s],
                actions=actions[s],
                values=values[s],
                advantages=advantages[s],
                returns=returns[s],
                old_actions_log_prob=log_prob[s],
                old_distribution_params=tuple(p[s] for p in params),
            )
