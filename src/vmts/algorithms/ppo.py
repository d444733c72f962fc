"""rsl_rl's PPO with void transitions masked out of the update (the env's NaN guard)."""

from __future__ import annotations

import functools

import torch
from rsl_rl.algorithms import PPO
from tensordict import TensorDict

from vmts.algorithms.mini_batches import ordered_mini_batches


class MaskedPPO(PPO):
    """PPO that leaves out of the update the transitions the env flagged ``extras["invalid"]``.

    The env resets such an env (its action, state, reward or observation was not finite) and
    reports the step with reward 0 and ``done``, so no return crosses it. Here the step gets
    advantage 0 (no policy gradient), return = its value estimate (no value gradient), and the
    advantages are normalized over the valid transitions only. A non-finite stored action is
    replaced by 0 so that its log-probability stays finite. The feed-forward mini-batches are
    rsl_rl's, gathered once per update (:mod:`vmts.algorithms.mini_batches`). Everything else is
    rsl_rl's PPO.
    """

    def __init__(self, *args, **kwargs) -> None:  # rsl_rl's signature
        super().__init__(*args, **kwargs)
        st = self.storage
        self.invalid = torch.zeros(st.num_transitions_per_env, st.num_envs, 1, dtype=torch.bool, device=self.device)
        """[T, N, 1] transitions of the current rollout that are masked out of the update."""
        if not (self.actor.is_recurrent or self.critic.is_recurrent):  # rsl_rl's update asks the storage for them
            self.storage.mini_batch_generator = functools.partial(ordered_mini_batches, st)  # type: ignore[method-assign]

    def process_env_step(
        self, obs: TensorDict, rewards: torch.Tensor, dones: torch.Tensor, extras: dict[str, torch.Tensor]
    ) -> None:
        """Record one environment step and whether it was void."""
        step = self.storage.step
        invalid = extras.get("invalid")
        if invalid is None:
            self.invalid[step] = False
        else:
            self.invalid[step] = invalid.view(-1, 1).to(self.device)
            if invalid.any() and self.transition.actions is not None:
                self.transition.actions = torch.nan_to_num(self.transition.actions, 0.0, 0.0, 0.0)
        super().process_env_step(obs, rewards, dones, extras)

    def compute_returns(self, obs: TensorDict) -> None:
        """rsl_rl's GAE, then the void transitions' advantages zeroed and the rest normalized."""
        per_batch = self.normalize_advantage_per_mini_batch
        self.normalize_advantage_per_mini_batch = True  # normalize here, over the valid entries only
        try:
            super().compute_returns(obs)
        finally:
            self.normalize_advantage_per_mini_batch = per_batch
        st, void = self.storage, self.invalid
        st.returns = torch.where(void, st.values, st.returns)
        st.advantages = torch.where(void, 0.0, st.advantages)
        if not per_batch:
            valid = st.advantages[~void]
            if valid.numel() > 1:
                normed = (st.advantages - valid.mean()) / (valid.std() + 1e-8)
                st.advantages = torch.where(void, 0.0, normed)
