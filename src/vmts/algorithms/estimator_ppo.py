"""PPO whose actor trains state estimators with it (PIE): the stored rollout gets each step's next frame.

PIE's implicit estimator reconstructs the next proprioceptive frame o_{t+1}, which the env only
hands over one step later: ``process_env_step`` receives the observation after the step, so it
stores that observation's o_t group as the target of the step just taken (``next_policy``) with
``next_valid`` = not done (after a reset the next frame belongs to another episode). The keys ride
in the rollout's observation TensorDict, so rsl_rl's shuffled mini-batches carry them to the
actor, whose forward pass adds its estimator loss to PPO's (``vmts.policies.pie``). Everything
else is :class:`~vmts.algorithms.ppo.MaskedPPO`; ``update`` also returns the mean of each
estimator term.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from vmts.algorithms.ppo import MaskedPPO
from vmts.policies.pie import NEXT_KEY, NEXT_VALID_KEY


class EstimatorPPO(MaskedPPO):
    """:class:`MaskedPPO` that stores each step's next o_t for the actor's estimator loss.

    Args:
        next_group: The observation group whose next value is the target (o_t, "policy").
        *args, **kwargs: rsl_rl's ``PPO`` arguments.
    """

    def __init__(self, *args, next_group: str = "policy", **kwargs) -> None:  # noqa: ANN002, ANN003
        super().__init__(*args, **kwargs)
        self.next_group = next_group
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
