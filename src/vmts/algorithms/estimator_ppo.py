"""PPO whose actor trains state estimators with it (PIE): the stored rollout gets each step's next frame.

PIE's implicit estimator reconstructs the next proprioceptive frame o_{t+1}, which the env only
hands over one step later: ``process_env_step`` receives the observation after the step, so it
stores that observation's o_t group as the target of the step just taken (``next_policy``) with
``next_valid`` = not done (after a reset the next frame belongs to another episode). The keys ride
in the rollout's observation TensorDict, so rsl_rl's shuffled mini-batches carry them to the
actor, whose forward pass adds its estimator loss to PPO's (``vmts.policies.pie``). Everything
else is :class:`~vmts.algorithms.ppo.MaskedPPO`; ``update`` also returns the mean of each
estimator term. With ``frame_group`` its mini-batches are shuffled in blocks of the consecutive
steps of one env that hold one frame of that group (:mod:`vmts.algorithms.frame_blocks`), so an
actor that encodes each held camera frame once does so in the update too.
"""

from __future__ import annotations

import functools

import torch
from tensordict import TensorDict

from vmts.algorithms.frame_blocks import frame_block_mini_batches
from vmts.algorithms.ppo import MaskedPPO
from vmts.errors import ConfigError
from vmts.policies.pie import NEXT_KEY, NEXT_VALID_KEY


class EstimatorPPO(MaskedPPO):
    """:class:`MaskedPPO` that stores each step's next o_t for the actor's estimator loss.

    Args:
        next_group: The observation group whose next value is the target (o_t, "policy").
        frame_group: Stored observation group whose frames make the shuffled blocks of the
            mini-batches (PIE: "depth"); None: rsl_rl's shuffle of single steps.
        *args, **kwargs: rsl_rl's ``PPO`` arguments.
    """

    def __init__(self, *args, next_group: str = "policy", frame_group: str | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.next_group = next_group
        self.frame_group = frame_group
        if frame_group is not None:  # rsl_rl's update asks the storage for its mini-batches: hand it ours
            if self.actor.is_recurrent or self.critic.is_recurrent:
                raise ConfigError(
                    f"frame_group {frame_group!r} shuffles feed-forward mini-batches; a recurrent actor or critic "
                    "trains on whole trajectories (rsl_rl's recurrent generator): set frame_group=None"
                )
            if frame_group not in self.storage.observations:
                raise ConfigError(
                    f"frame_group {frame_group!r} is not a stored observation group; expected one of "
                    f"{sorted(self.storage.observations.keys())}"
                )
            self.storage.mini_batch_generator = functools.partial(  # type: ignore[method-assign]
                frame_block_mini_batches, self.storage, frame_group=frame_group
            )
        obs = self.storage.observations
        t, n = obs.batch_size
        obs[NEXT_KEY] = torch.zeros(t, n, obs[next_group].shape[-1], device=self.device)
        obs[NEXT_VALID_KEY] = torch.zeros(t, n, 1, device=self.device)

    def process_env_step(
        self, obs: TensorDict, rewards: torch.Tensor, dones: torch.Tensor, extras: dict[str, torch.Tensor]
    ) -> None:
        """Store the step's next frame (the o_t of ``obs``) and whether it continues the episode, then record it."""
        step = self.storage.step
        stored = self.storage.observations
        stored[NEXT_KEY][step] = obs[self.next_group].to(self.device)
        stored[NEXT_VALID_KEY][step] = (~dones.view(-1, 1).bool()).float().to(self.device)
        super().process_env_step(obs, rewards, dones, extras)

    def update(self) -> dict[str, float]:
        """PPO's update; the losses also hold the actor's estimator terms (``pie_<term>``)."""
        out = super().update()
        pop = getattr(self.actor, "pop_estimator_losses", None)
        if pop is not None:
            out.update(pop())
        return out
