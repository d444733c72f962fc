"""Accuracy of PIE's state estimators on held-out rollouts: velocity, foot clearance and height-map RMSE.

The PIE checkpoint's deterministic policy walks robots of an unseen seed on the tile protocol's
world; at every step of an alive robot its estimates are compared with the simulator's truth, in
physical units: base velocity (m/s, body frame), the two feet's clearance above the ground under
them (m) and the 11 x 11 height map (m). The zero estimate (predicting 0 everywhere) is reported
beside each RMSE as the scale against which the estimate is good or not.
"""

from __future__ import annotations

import copy
import math
from typing import Any, cast

import torch

from vmts.envs.observations import FOOT_CLEARANCE_SCALE
from vmts.errors import ConfigError
from vmts.evaluation.evaluate import EvalCfg, make_eval_env
from vmts.evaluation.policy import load_policy, load_train_cfg


def estimator_accuracy(
    checkpoint: str, num_envs: int = 64, duration_s: float = 10.0, seed: int = 7, level: int = 3
) -> dict:
    """RMSE of each estimate over the alive robot-steps of one rollout, beside the zero estimate's.

    Raises:
        ConfigError: the checkpoint is not of a method with estimators (PIE).
    """
    train_cfg, data = load_train_cfg(checkpoint)
    if train_cfg.method != "pie":
        raise ConfigError(f"checkpoint {checkpoint!r} is of method {train_cfg.method!r}; estimators are PIE's")
    level = level if train_cfg.env.terrain.kind != "flat" else -1
    cfg = EvalCfg(checkpoint, num_envs=num_envs, duration_s=duration_s, seed=seed, terrain_level=level)
    env = make_eval_env(copy.deepcopy(train_cfg.env), cfg)
    sums = {k: [0.0, 0.0] for k in ("velocity_m_s", "clearance_m", "height_map_m")}
    count = 0
    try:
        policy = load_policy(data, train_cfg, env)
        actor = cast(Any, policy).actor  # the checkpoint's actor (load_policy's _ActorPolicy)
        lin_vel_scale = env.cfg.obs_scales.lin_vel
        alive = torch.ones(env.num_envs, dtype=torch.bool)
        obs = env.get_observations()
        for _ in range(int(round(duration_s / env.dt))):
            est = actor.estimates(obs)
            truth, rows = obs["estimator_targets"], alive
            pairs = {
                "velocity_m_s": (est["velocity"] / lin_vel_scale, truth[:, :3] / lin_vel_scale),
                "clearance_m": (est["clearance"] / FOOT_CLEARANCE_SCALE, truth[:, 3:5] / FOOT_CLEARANCE_SCALE),
                "height_map_m": (est["height_map"], obs["height_map"]),
            }
            for k, (e, t) in pairs.items():
                sums[k][0] += float((e - t)[rows].square().mean(dim=1).sum())
                sums[k][1] += float(t[rows].square().mean(dim=1).sum())
            count += int(rows.sum())
            obs, _, dones, _ = env.step(policy(obs))
            policy.reset(dones)
            alive &= ~dones
    finally:
        env.close()
    n = max(count, 1)
    return {
        "checkpoint": checkpoint,
        "iteration": int(data["iter"]),
        "settings": {"num_envs": num_envs, "duration_s": duration_s, "seed": seed, "terrain_level": level},
        "robot_steps": count,
        **{f"{k}_rmse": math.sqrt(v[0] / n) for k, v in sums.items()},
        **{f"{k}_zero_estimate_rmse": math.sqrt(v[1] / n) for k, v in sums.items()},
    }
