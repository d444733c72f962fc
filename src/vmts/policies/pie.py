"""PIE's actor (Luo et al., RA-L 2024): one network that acts on depth and proprioception and estimates the state.

PIE trains in a single phase (asymmetric PPO: this actor, the shared privileged critic). Its actor
sees the last 2 depth frames and the last 10 proprioceptive frames; a fused encoder feeds
estimator heads whose outputs are the policy's input, and the estimators are trained with the
policy. PIE has no public code; this is our reading, sized for 2 CPU cores:

    depth [2, H, W] --DepthEncoder (2 input channels)--> 32 ─┐
    history [10, 29] --MLP---------------------------> 64 ─┴─ MLP -> f (128)
    f -> explicit heads: base velocity v (3), foot clearances c (2)       (regression on the truth)
    f -> implicit VAE: mu, log sigma^2 (16 each)                           (KL to N(0, I))
    f -> terrain latent t (16) -> decoder -> height map (121)            (reconstruction)
    [z ~ N(mu, sigma^2), v, c, t] -> decoder -> o_{t+1} (29)              (reconstruction of the next frame)
    action head: MLP on [o_t, v, c, mu, t] -> mean of one Gaussian with learned std

Choices where PIE is not specific, each stated:

- **No transformer and no GRU.** PIE fuses with a transformer, then a GRU; here an MLP fuses the
  CNN and history latents. The 10-frame history and the 2 frames carry the temporal context, the
  actor stays feed-forward (rsl_rl's PPO mini-batches stay flat), and a CNN through recurrent
  PPO would not fit a 2-core budget.
- **The policy reads mu, not a sample**, so PPO's probability ratio stays exact; the decoder reads
  a reparameterized sample (the VAE's training signal).
- **Loss weights** (``PIECfg``): velocity 1, clearance 1, height map 1, next frame 1, KL 1e-3.
  Every target is in units of order 1 (velocity x 2 as o_p, clearances in 10 cm, the height map
  in metres, the next frame normalized by the actor's own running normalizer), so equal weights
  give equal say; the KL weight is a beta-VAE's small beta so the latent is not collapsed to the
  prior. Not tuned.
- **Mini-batches in camera-frame blocks.** The PPO update shuffles blocks (the consecutive steps
  of one env that hold one depth frame) instead of single steps (:mod:`vmts.algorithms.frame_blocks`),
  so each frame is encoded once per mini-batch; the update's gradient stays unbiased
  (``PIECfg.frame_blocks``; ``benchmarks/methods.py`` measures what it saves).
- **Joint gradients.** The estimator losses are added to PPO's loss (through
  :class:`~vmts.policies.experts.AddAuxiliaryLoss`, which back-propagates them with PPO's
  gradient, clipped with it), and PPO's gradient also reaches the estimates: one network, one loss,
  as PIE trains it.

The targets come from the observation groups ``estimator_targets`` (velocity and clearances, from
the simulator), ``height_map`` (the privileged height map) and the two keys the algorithm adds to
its stored rollout, ``next_policy`` and ``next_valid`` (:class:`~vmts.algorithms.estimator_ppo.EstimatorPPO`);
acting and export need none of them.
"""

from __future__ import annotations

import copy
from typing import Any, cast

import torch
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP
from tensordict import TensorDict
from torch import nn

from vmts.errors import ConfigError
from vmts.policies.deterministic import deterministic_output
from vmts.policies.experts import AddAuxiliaryLoss
from vmts.policies.held_frames import HeldFrameCache, encode_held_frames
from vmts.policies.student import DepthEncoder

NEXT_KEY, NEXT_VALID_KEY = "next_policy", "next_valid"
"""Keys of the next frame o_{t+1} [B, D] and its validity [B, 1] in a stored rollout's observations."""


class PIEActor(MLPModel):
    """Feed-forward Gaussian actor with PIE's estimator heads (rsl_rl's model interface).

    Args:
        obs: Observation groups (their sizes are read here).
        obs_groups: rsl_rl's map of observation sets to groups.
        obs_set: This model's set ("actor").
        output_dim: Number of actions.
        hidden_dims: Hidden layers of the action head.
        activation: Activation of every MLP.
        obs_normalization: Running mean/std normalization of o_t (and of the history frames).
        distribution_cfg: rsl_rl distribution of the actions (a Gaussian).
        proprio_group, history_group, depth_group: o_t [B, D], the last L frames [B, L, D], depth [B, F, H, W].
        targets_group: Velocity and clearance targets [B, 3 + 2] (training only).
        height_map_group: Height-map target [B, P] (training only).
        depth_dim, history_dim, fusion_dim: Sizes of the depth, history and fused latents.
        vae_dim, terrain_dim: Sizes of the implicit VAE latent and the terrain latent.
        loss_weights: Weights of "velocity", "clearance", "height_map", "next_frame", "kl".
    """

    obs_normalizer: Any
    """rsl_rl's running normalizer of o_t (or an identity)."""

    is_recurrent: bool = False

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        hidden_dims: tuple[int, ...] | list[int] = (128, 128),
        activation: str = "elu",
        obs_normalization: bool = True,
        distribution_cfg: dict | None = None,
        proprio_group: str = "policy",
        history_group: str = "proprio_history",
        depth_group: str = "depth",
        targets_group: str = "estimator_targets",
        height_map_group: str = "height_map",
        depth_dim: int = 32,
        history_hidden_dims: tuple[int, ...] | list[int] = (128,),
        history_dim: int = 64,
        fusion_dim: int = 128,
        vae_dim: int = 16,
        terrain_dim: int = 16,
        decoder_hidden_dims: tuple[int, ...] | list[int] = (64,),
        loss_weights: dict[str, float] | None = None,
    ) -> None:
        self._groups = (proprio_group, history_group, depth_group)
        self._dims = {"vae": vae_dim, "terrain": terrain_dim, "velocity": 3, "clearance": 2}
        super().__init__(
            obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization, distribution_cfg
        )
        hist, depth = obs[history_group], obs[depth_group]
        self.history_length = int(hist.shape[1])
        self.depth_shape = tuple(int(s) for s in depth.shape[1:])
        self.targets_group, self.height_map_group = targets_group, height_map_group
        height_dim = int(obs[height_map_group].shape[-1]) if height_map_group in obs else 0
        frames, rows, cols = self.depth_shape
        self.depth_encoder = DepthEncoder(rows, cols, depth_dim, frames=frames)
        self.history_encoder = MLP(
            self.history_length * self.obs_dim, history_dim, list(history_hidden_dims), activation
        )
        self.fusion = nn.Sequential(nn.Linear(depth_dim + history_dim, fusion_dim), nn.ELU())
        self.velocity_head = nn.Linear(fusion_dim, 3)
        self.clearance_head = nn.Linear(fusion_dim, 2)
        self.vae_head = nn.Linear(fusion_dim, 2 * vae_dim)
        self.terrain_head = nn.Linear(fusion_dim, terrain_dim)
        code = vae_dim + 3 + 2 + terrain_dim
        self.next_frame_decoder = MLP(code, self.obs_dim, list(decoder_hidden_dims), activation)
        self.height_map_decoder = MLP(terrain_dim, max(height_dim, 1), list(decoder_hidden_dims), activation)
        self.loss_weights = {"velocity": 1.0, "clearance": 1.0, "height_map": 1.0, "next_frame": 1.0, "kl": 1e-3}
        if loss_weights:
            unknown = sorted(set(loss_weights) - set(self.loss_weights))
            if unknown:
                raise ConfigError(f"unknown PIE loss weights {unknown}; expected {sorted(self.loss_weights)}")
            self.loss_weights.update(loss_weights)
        self.last_estimates: dict[str, torch.Tensor] = {}
        """Detached outputs of the last forward pass: velocity [B, 3], clearance [B, 2], terrain_latent [B, T]
        (and height_map [B, P] when the estimator loss ran)."""
        self._loss_sums: dict[str, float] = {}
        self._loss_count = 0
        self._depth_cache = HeldFrameCache()

    # ------------------------------------------------------------------ MLPModel interface
    def _get_obs_dim(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str) -> tuple[list[str], int]:
        proprio, history, depth = self._groups
        missing = [g for g in self._groups if g not in obs_groups[obs_set]]
        if missing:
            raise ConfigError(f"PIE's actor needs observation groups {list(self._groups)}; {obs_set!r} lacks {missing}")
        d = obs[proprio].shape[-1]
        if obs[history].dim() != 3 or obs[history].shape[-1] != d or obs[depth].dim() != 4:
            raise ConfigError(
                f"PIE's actor needs {proprio!r} [B, D], {history!r} [B, L, D] and {depth!r} [B, F, H, W], got "
                f"{tuple(obs[proprio].shape)}, {tuple(obs[history].shape)} and {tuple(obs[depth].shape)}"
            )
        return [proprio], int(d)

    def _get_latent_dim(self) -> int:
        return self.obs_dim + 3 + 2 + self._dims["vae"] + self._dims["terrain"]

    def get_latent(
        self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: object = None
    ) -> torch.Tensor:
        """[B, |o_t| + 3 + 2 + vae + terrain]: o_t and the estimates; adds the estimator loss when training."""
        proprio, history, depth = self._groups
        o_t = self.obs_normalizer(obs[proprio])
        hist = self.obs_normalizer(obs[history]).flatten(1)
        f = self.fusion(torch.cat([self.depth_latent(obs[depth]), self.history_encoder(hist)], dim=-1))
        v, c = self.velocity_head(f), self.clearance_head(f)
        mu, log_var = self.vae_head(f).chunk(2, dim=-1)
        t = self.terrain_head(f)
        latent = torch.cat([o_t, v, c, mu, t], dim=-1)
        self.last_estimates = {"velocity": v.detach(), "clearance": c.detach(), "terrain_latent": t.detach()}
        if self.training and torch.is_grad_enabled() and self.targets_group in obs:
            aux = self.estimator_loss(obs, v, c, mu, log_var, t)
            latent = AddAuxiliaryLoss.apply(latent, aux)
        return latent

    def depth_latent(self, depth: torch.Tensor) -> torch.Tensor:
        """[B, F, H, W] stacked frames -> [B, depth_dim], each distinct stack encoded once.

        Without gradient (rollouts, evaluation) an env's unchanged stack reuses its cached latent;
        with gradient (the PPO update) a stack equal to the one before it in the batch shares its
        latent (the frame-block mini-batches of :class:`~vmts.algorithms.estimator_ppo.EstimatorPPO`
        put a held frame's steps next to each other). Both give the numbers of encoding every row.
        """
        if torch.is_grad_enabled():
            return encode_held_frames(self.depth_encoder, depth[:, None])[:, 0]
        return self._depth_cache(self.depth_encoder, depth)

    def estimator_loss(
        self,
        obs: TensorDict,
        v: torch.Tensor,
        c: torch.Tensor,
        mu: torch.Tensor,
        log_var: torch.Tensor,
        t: torch.Tensor,
    ) -> torch.Tensor:
        """The weighted sum of PIE's estimator terms for one batch (each recorded for the logs).

        Terms (means over the batch): velocity and clearance MSE against ``estimator_targets``;
        height-map MSE of the terrain decoder; next-frame MSE of the VAE decoder against the
        normalized o_{t+1} (only where ``next_valid``; absent keys skip the term); KL of
        N(mu, sigma^2) to N(0, I), summed over the latent.
        """
        w, targets = self.loss_weights, obs[self.targets_group]
        terms = {
            "velocity": (v - targets[:, :3]).square().mean(),
            "clearance": (c - targets[:, 3:5]).square().mean(),
            "kl": (-0.5 * (1 + log_var - mu.square() - log_var.exp()).sum(dim=-1)).mean(),
        }
        height_map = self.height_map_decoder(t)
        self.last_estimates["height_map"] = height_map.detach()
        if self.height_map_group in obs:
            terms["height_map"] = (height_map - obs[self.height_map_group]).square().mean()
        if NEXT_KEY in obs:
            z = mu + torch.randn_like(mu) * (0.5 * log_var).exp()
            pred = self.next_frame_decoder(torch.cat([z, v, c, t], dim=-1))
            with torch.no_grad():
                target = self.obs_normalizer(obs[NEXT_KEY])
            valid = obs[NEXT_VALID_KEY].float()
            err = (pred - target).square().mean(dim=-1, keepdim=True)
            terms["next_frame"] = (err * valid).sum() / valid.sum().clamp(min=1.0)
        total = sum(w[k] * term for k, term in terms.items())
        for k, term in terms.items():
            self._loss_sums[k] = self._loss_sums.get(k, 0.0) + float(term.detach())
        self._loss_count += 1
        return cast(torch.Tensor, total)  # a sum of tensor terms (at least the PPO one)

    def estimates(self, obs: TensorDict) -> dict[str, torch.Tensor]:
        """The estimator outputs of a batch, in the units of their targets (no loss, no gradient).

        Returns ``velocity`` [B, 3] (as ``estimator_targets[:, :3]``), ``clearance`` [B, 2] (as
        ``estimator_targets[:, 3:5]``) and ``height_map`` [B, P] (as the ``height_map`` group).
        """
        with torch.no_grad():
            training = self.training
            self.eval()
            try:
                self.get_latent(obs)
                est = dict(self.last_estimates)
                est["height_map"] = self.height_map_decoder(est.pop("terrain_latent"))
            finally:
                self.train(training)
        return est

    def pop_estimator_losses(self) -> dict[str, float]:
        """Mean of each estimator term since the last call (``pie_<term>``, logged as ``loss/pie_<term>``); resets."""
        out = {f"pie_{k}": v / max(self._loss_count, 1) for k, v in self._loss_sums.items()}
        self._loss_sums, self._loss_count = {}, 0
        return out

    def update_normalization(self, obs: TensorDict) -> None:
        """Update the o_t normalizer from a batch of observations."""
        if self.obs_normalization:
            self.obs_normalizer.update(obs[self._groups[0]].reshape(-1, self.obs_dim))

    def as_onnx(self, verbose: bool = False) -> nn.Module:
        """The deterministic actor for ONNX: (o_t, history, depth) -> actions."""
        return _OnnxPIE(self)

    def as_jit(self) -> nn.Module:
        """The same module (TorchScript-traceable)."""
        return _OnnxPIE(self)


class _OnnxPIE(nn.Module):
    """One deterministic step of PIE's actor (normalizer inside, no estimator decoders)."""

    obs_normalizer: nn.Module
    depth_encoder: nn.Module
    history_encoder: nn.Module
    fusion: nn.Module
    mlp: nn.Module
    velocity_head: nn.Module
    clearance_head: nn.Module
    vae_head: nn.Module
    terrain_head: nn.Module

    is_recurrent: bool = False

    def __init__(self, model: PIEActor) -> None:
        super().__init__()
        for name in ("obs_normalizer", "depth_encoder", "history_encoder", "fusion", "mlp"):
            setattr(self, name, copy.deepcopy(getattr(model, name)))
        for name in ("velocity_head", "clearance_head", "vae_head", "terrain_head"):
            setattr(self, name, copy.deepcopy(getattr(model, name)))
        self.deterministic_output = deterministic_output(model)
        self.obs_dim, self.history_length, self.depth_shape = model.obs_dim, model.history_length, model.depth_shape

    def forward(self, obs: torch.Tensor, history: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        """[B, D] o_t, [B, L, D] history, [B, F, H, W] depth -> [B, A] actions."""
        o_t = self.obs_normalizer(obs)
        hist = self.obs_normalizer(history).flatten(1)
        f = self.fusion(torch.cat([self.depth_encoder(depth), self.history_encoder(hist)], dim=-1))
        mu = self.vae_head(f).chunk(2, dim=-1)[0]
        latent = torch.cat([o_t, self.velocity_head(f), self.clearance_head(f), mu, self.terrain_head(f)], dim=-1)
        return self.deterministic_output(self.mlp(latent))

    def get_dummy_inputs(self) -> tuple[torch.Tensor, ...]:
        """Representative inputs for tracing (one robot)."""
        return (
            torch.zeros(1, self.obs_dim),
            torch.zeros(1, self.history_length, self.obs_dim),
            torch.zeros(1, *self.depth_shape),
        )

    @property
    def input_names(self) -> list[str]:
        """ONNX input names."""
        return ["obs", "proprio_history", "depth"]

    @property
    def output_names(self) -> list[str]:
        """ONNX output names."""
        return ["actions"]
