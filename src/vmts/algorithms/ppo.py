"""rsl_rl's PPO with void transitions masked out of the update (the env's NaN guard)."""

from __future__ import annotations

import functools

import torch
from rsl_rl.algorithms import PPO
from tensordict import TensorDict

from vmts.algorithms.mini_batches import ordered_mini_batches

VALUE_CHUNK = 4096
"""Rows per critic pass when the rollout is valued: a chunk's activations stay in the CPU's caches."""


class MaskedPPO(PPO):
    """PPO that leaves out of the update the transitions the env flagged ``extras["invalid"]``.

    The env resets such an env (its action, state, reward or observation was not finite) and
    reports the step with reward 0 and ``done``, so no return crosses it. Here the step gets
    advantage 0 (no policy gradient), return = its value estimate (no value gradient), and the
    advantages are normalized over the valid transitions only. A non-finite stored action is
    replaced by 0 so that its log-probability stays finite.

    Two changes of where work happens, neither of what is computed:

    - A feed-forward critic values the whole rollout in one batched pass when the rollout is done
      (:meth:`compute_returns`) instead of one pass per step in :meth:`act`: its weights and
      normalizer do not change during a rollout, so the values are rsl_rl's, and so is the
      bootstrapping of time-outs (r += gamma V(s_t) where the episode timed out), which is applied
      with them. The rollout's steps, where the physics holds the cores, lose the critic's forward
      pass; the one batched pass runs at the update's thread count.
    - The feed-forward mini-batches are rsl_rl's, gathered once per update
      (:mod:`vmts.algorithms.mini_batches`).

    Everything else is rsl_rl's PPO.
    """

    def __init__(self, *args, **kwargs) -> None:  # noqa: ANN002, ANN003 (rsl_rl's signature)
        super().__init__(*args, **kwargs)
        st = self.storage
        self.invalid = torch.zeros(st.num_transitions_per_env, st.num_envs, 1, dtype=torch.bool, device=self.device)
        """[T, N, 1] transitions of the current rollout that are masked out of the update."""
        if not (self.actor.is_recurrent or self.critic.is_recurrent):  # rsl_rl's update asks the storage for them
            self.storage.mini_batch_generator = functools.partial(ordered_mini_batches, st)  # type: ignore[method-assign]
        self.batched_values = not self.critic.is_recurrent
        """Value the rollout in one critic pass at its end (a recurrent critic is valued step by step)."""
        self.time_outs = torch.zeros(st.num_transitions_per_env, st.num_envs, 1, device=self.device)
        """[T, N, 1] 1 where the step's episode timed out: bootstrapped once the rollout is valued."""
        self._no_values = torch.zeros(st.num_envs, 1, device=self.device)

    def act(self, obs: TensorDict) -> torch.Tensor:
        """Sample actions and record the transition; with :attr:`batched_values` the critic is left for later."""
        if not self.batched_values:
            return super().act(obs)
        tr = self.transition
        tr.hidden_states = (self.actor.get_hidden_state(), self.critic.get_hidden_state())
        tr.actions = self.actor(obs, stochastic_output=True).detach()
        tr.values = self._no_values  # valued with the whole rollout in compute_returns
        tr.actions_log_prob = self.actor.get_output_log_prob(tr.actions).detach()
        tr.distribution_params = tuple(p.detach() for p in self.actor.output_distribution_params)
        tr.observations = obs
        return tr.actions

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
        if self.batched_values:  # rsl_rl's bootstrap adds gamma * 0 now; compute_returns adds gamma * V(s_t)
            time_outs = extras.get("time_outs")
            self.time_outs[step] = 0.0 if time_outs is None else time_outs.view(-1, 1).to(self.device)
        super().process_env_step(obs, rewards, dones, extras)

    def value_rollout(self) -> None:
        """Fill the storage's values with one critic pass over the rollout and bootstrap its time-outs."""
        st = self.storage
        obs = st.observations.flatten(0, 1)
        chunks = [self.critic(obs[i : i + VALUE_CHUNK]).detach() for i in range(0, obs.batch_size[0], VALUE_CHUNK)]
        st.values.copy_(torch.cat(chunks).view_as(st.values))
        st.rewards += self.gamma * st.values * self.time_outs

    def compute_returns(self, obs: TensorDict) -> None:
        """rsl_rl's GAE, then the void transitions' advantages zeroed and the rest normalized."""
        if self.batched_values:
            self.value_rollout()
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
