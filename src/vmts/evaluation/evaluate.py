"""The paper's evaluation protocol: velocity error, base height error and survival time.

N robots get random commands (resampled as in training) and run for a fixed duration without
resets: a robot that falls stays dead, its survival time is the time of the fall, and its
errors are averaged over the steps it was alive. The zero-action policy (PD targets at the
default pose) is evaluated in the same call as a reference.
"""

from __future__ import annotations

import copy
import json
import math
import platform
from dataclasses import asdict, dataclass

import torch

from vmts.envs.config import EnvCfg, check_env_memory
from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.policy import Policy, load_policy, load_train_cfg, zero_policy
from vmts.outputs import atomic_write_text, check_output

MAX_DURATION_S = 3600.0
"""Longest evaluation accepted (the paper's runs are 100 s)."""


@dataclass
class EvalCfg:
    """``vmts eval``: evaluate a checkpoint."""

    checkpoint: str
    """Checkpoint file (model_*.pt) written by ``vmts train``."""
    num_envs: int = 64
    """Robots evaluated in parallel."""
    duration_s: float = 20.0
    """Seconds each robot runs (paper: 100 s)."""
    seed: int = 1
    """Seed of commands, spawn states and physics randomization."""
    randomize_physics: bool = True
    """Keep the training's domain randomization of mass, friction, gains, delay."""
    pushes: bool = False
    """Keep the training's random pushes."""
    depth: str = "camera"
    """Students: "camera" (their real depth images) or "far" (every pixel at the far clip, i.e. a
    blinded camera): the difference shows whether the student uses its camera."""
    zero_action_baseline: bool = True
    """Also evaluate the zero-action policy."""
    terrain_level: int = -1
    """On terrain: put every robot on this level (-1: the random initial levels of training)."""
    output: str = ""
    """Write the JSON here as well as printing it."""


def eval_env_cfg(base: EnvCfg, cfg: EvalCfg) -> EnvCfg:
    """The training env config turned into the evaluation one."""
    if cfg.num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {cfg.num_envs}")
    check_env_memory(cfg.num_envs, "num_envs")
    if not (math.isfinite(cfg.duration_s) and 0 < cfg.duration_s <= MAX_DURATION_S):
        raise ValueError(f"duration_s must be a number of seconds in (0, {MAX_DURATION_S:g}], got {cfg.duration_s}")
    base.num_envs = cfg.num_envs
    base.seed = cfg.seed
    base.episode_length_s = cfg.duration_s + 1.0  # no timeout inside the window
    base.randomization.enabled = cfg.randomize_physics
    if not cfg.pushes:
        base.randomization.push_interval_s = 0.0
    base.terrain.curriculum = False
    if cfg.terrain_level != -1:
        if base.terrain.kind == "flat":
            raise ValueError(
                f"terrain_level {cfg.terrain_level} given, but the checkpoint was trained on flat ground, which has "
                "no levels; expected -1 (the default)"
            )
        if not 0 <= cfg.terrain_level < base.terrain.num_levels:
            raise ValueError(
                f"terrain_level {cfg.terrain_level} must be -1 (training's initial levels) or in "
                f"[0, {base.terrain.num_levels - 1}]"
            )
    return base


def make_eval_env(base: EnvCfg, cfg: EvalCfg) -> LocomotionEnv:
    """The evaluation env, with robots moved to ``cfg.terrain_level`` where one is given."""
    env = LocomotionEnv(eval_env_cfg(base, cfg), device="cpu")
    if cfg.terrain_level >= 0 and base.terrain.kind != "flat":
        env.place_on_level(cfg.terrain_level)
    return env


def rollout_metrics(env: LocomotionEnv, policy: Policy, duration_s: float) -> dict:
    """Run ``policy`` for ``duration_s``; the protocol's metrics over all robots and per terrain type."""
    n, dev = env.num_envs, env.device
    steps = int(round(duration_s / env.dt))
    alive = torch.ones(n, dtype=torch.bool, device=dev)
    survival = torch.full((n,), float(steps), device=dev)
    sums = {k: torch.zeros(n, device=dev) for k in ("vel", "yaw", "height")}
    alive_steps = torch.zeros(n, device=dev)
    target = env.cfg.rewards.params.base_height_target_m
    obs = env.get_observations()
    for t in range(steps):
        command = env.commands.clone()  # the command this step is taken under (heading commands update it)
        obs, _, dones, _ = env.step(policy(obs))
        policy.reset(dones)
        # Errors are read before the env resets a fallen robot: step() reports the pre-reset
        # state through its done flags, so only still-alive, not-done robots are counted.
        counted = alive & ~dones
        v_err = torch.linalg.norm(command[:, :2] - env.base_lin_vel_b[:, :2], dim=1)
        sums["vel"] += torch.where(counted, v_err, 0.0)
        sums["yaw"] += torch.where(counted, torch.abs(command[:, 2] - env.base_ang_vel_b[:, 2]), 0.0)
        sums["height"] += torch.where(counted, torch.abs(env.base_height - target), 0.0)
        alive_steps += counted.float()
        newly_dead = alive & dones
        survival[newly_dead] = float(t + 1)
        alive &= ~dones
    denom = torch.clamp(alive_steps, min=1.0)
    per_env = {
        "lin_vel_error_m_s": sums["vel"] / denom,
        "yaw_rate_error_rad_s": sums["yaw"] / denom,
        "base_height_error_m": sums["height"] / denom,
        "survival_time_s": survival * env.dt,
        "survival_fraction": alive.float(),
    }
    out: dict = {k: float(v.mean()) for k, v in per_env.items()}
    types = env.terrain.terrain_type()
    if env.terrain.num_types > 1:
        out["per_terrain_type"] = {
            name: {
                "num_robots": int((types == k).sum()),
                **{m: float(v[types == k].mean()) for m, v in per_env.items()},
            }
            for k, name in enumerate(env.terrain.type_names)
            if (types == k).any()
        }
    return out


def evaluate(cfg: EvalCfg) -> dict:
    """Evaluate a checkpoint (and the zero-action baseline) under the protocol."""
    if cfg.depth not in DEPTH_MODES:
        raise ValueError(f"--depth must be one of {list(DEPTH_MODES)}, got {cfg.depth!r}")
    train_cfg, data = load_train_cfg(cfg.checkpoint)
    if cfg.depth != "camera" and not train_cfg.env.depth_camera.enabled:
        raise ValueError(
            f"--depth {cfg.depth!r} is for students; checkpoint of method {train_cfg.method!r} has no camera"
        )
    env = make_eval_env(copy.deepcopy(train_cfg.env), cfg)
    try:
        result: dict = {"checkpoint": cfg.checkpoint, "iteration": int(data["iter"])}
        policy = load_policy(data, train_cfg, env)
        if cfg.depth == "far":
            policy = _FarDepth(policy)
        result["policy"] = rollout_metrics(env, policy, cfg.duration_s)
        if cfg.zero_action_baseline:
            env.close()
            env = make_eval_env(copy.deepcopy(train_cfg.env), cfg)
            result["zero_action"] = rollout_metrics(env, zero_policy(env), cfg.duration_s)
    finally:
        env.close()
    result["settings"] = asdict(cfg)
    result["terrain"] = asdict(train_cfg.env.terrain)
    result["machine"] = f"{platform.node()} {platform.processor() or platform.machine()}"
    return result


DEPTH_MODES = ("camera", "far")
"""What a student's depth input is during an evaluation."""


class _FarDepth:
    """A policy whose depth input is replaced by the far clip everywhere (normalized +0.5)."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy

    def __call__(self, obs):  # noqa: ANN001, ANN204
        obs = obs.clone()
        obs["depth"] = torch.full_like(obs["depth"], 0.5)
        return self.policy(obs)

    def reset(self, dones: torch.Tensor) -> None:
        """Pass the reset on to the wrapped (recurrent) policy."""
        self.policy.reset(dones)


def run_eval_cli(cfg: EvalCfg) -> int:
    """``vmts eval``: print (and optionally write) the JSON."""
    if cfg.output:  # refused before the (long) evaluation, not after it
        check_output(cfg.output, (".json",), "--output", json_keys=EVAL_JSON_KEYS)
    result = evaluate(cfg)
    text = json.dumps(result, indent=2)
    print(text)
    if cfg.output:
        atomic_write_text(cfg.output, text + "\n")
    return 0


EVAL_JSON_KEYS = ("checkpoint", "iteration", "policy", "settings")
"""Top-level keys of every eval JSON: ``--output`` overwrites only files that hold them."""
