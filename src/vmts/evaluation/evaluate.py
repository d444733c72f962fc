"""Evaluation: velocity error, base height error and survival time (the paper's metrics).

N robots get random commands (resampled as in training) and run for a fixed duration without
resets: a robot that falls stays dead, its survival time is the time of the fall, and its
errors are averaged over the steps it was alive. The zero-action policy (PD targets at the
default pose) is evaluated in the same call as a reference. Two protocols
(``vmts.evaluation.protocol``): "tile" puts the robots on training's tiles at one level;
"paper" is the protocol of the paper's table (128 robots, 100 s, fixed proportions, large
worlds, several seeds with 95% confidence intervals).

Metrics, per robot, then averaged over robots (and over seeds):

- ``lin_vel_error_m_s``: mean over alive steps of |v_cmd_xy - v_xy| (body frame, m/s);
- ``yaw_rate_error_rad_s``: mean over alive steps of |w_cmd_z - w_z| (rad/s);
- ``base_height_error_m``: mean over alive steps of |h - h_target|, h measured against the ground
  under the robot as the reward measures it (``LocomotionEnv.base_height``);
- ``survival_time_s``: time to the first termination, the duration if none;
- ``survival_fraction``: share of robots alive at the end;
- ``on_terrain_fraction`` / ``on_platform_fraction`` (tile worlds): share of alive robot-time with
  the base inside the terrain part of its tile (0.5 m inside its edge) / on its spawn platform;
- ``walked_out_fraction`` (tile worlds): share of robots that, alive, took their base farther from
  the tile centre, in x or y, than the curriculum's promotion distance (``TerrainCfg.promote_threshold_m``, 2 m
  by default: past the first steps of a stair pyramid, onto the slope of a slope tile). Survival
  alone does not say a robot crossed its terrain: one that steps in place on its platform survives.
"""

from __future__ import annotations

import copy
import json
import math
import platform
import sys
from dataclasses import asdict, dataclass, replace
from typing import TypeVar

import torch

from vmts.envs.config import FRICTION_COMBINES, EnvCfg, check_env_memory, validate_env_cfg
from vmts.envs.locomotion import LocomotionEnv
from vmts.errors import ConfigError
from vmts.evaluation.policy import Policy, load_policy, load_train_cfg, zero_policy
from vmts.evaluation.protocol import PROTOCOLS, aggregate_seeds, paper_placement, paper_terrain_cfg, robot_counts
from vmts.outputs import atomic_write_text, check_output
from vmts.sensors.depth_artifacts import DepthArtifactsCfg
from vmts.training.config import TrainCfg
from vmts.validation import check_once

MAX_DURATION_S = 3600.0
"""Longest evaluation accepted (the paper's runs are 100 s)."""
TILE_RIM_M = 0.5
"""Width of a tile's edge band that is not its terrain (slopes end and rough ground fades out there)."""


@dataclass
class EvalCfg:
    """``vmts eval``: evaluate a checkpoint."""

    checkpoint: str
    """Checkpoint file (model_*.pt) written by ``vmts train``."""
    protocol: str = "tile"
    """"tile" (training's tiles at --terrain-level) or "paper" (the paper's table: 128 robots, 100 s,
    48 m worlds of every type at d = 1/3 and 2/3, 3 seeds; see vmts.evaluation.protocol)."""
    num_envs: int | None = None
    """Robots evaluated in parallel (default: the protocol's, tile 64, paper 128)."""
    duration_s: float | None = None
    """Seconds each robot runs (default: the protocol's, tile 20 s, paper 100 s)."""
    num_seeds: int | None = None
    """Seeds run one after the other: seed, seed + 1, ... (default: tile 1, paper 3)."""
    seed: int = 1
    """First seed of commands, spawn states and physics randomization."""
    randomize_physics: bool = True
    """Keep the training's domain randomization of mass, friction, gains, delay."""
    friction_combine: str = ""
    """The contact friction law (``RandomizationCfg.friction_combine``): "" (the checkpoint's
    training one), "sampled" or "average", to compare methods trained under different laws under one."""
    pushes: bool = False
    """Keep the training's random pushes."""
    depth: str = "camera"
    """Methods with a camera: "camera" (their real depth images), "far" (every pixel at the far clip,
    a blinded camera) or "flat" (the image the camera would give on flat ground from the same pose:
    the plane at the height of the ground under the base, legs in view): whether, and how, the
    policy uses what its camera sees."""
    depth_artifacts: bool = True
    """Methods with a camera: keep the D435i artifacts they were trained with (invalid pixels, holes,
    late frames, blank stretches; ``depth.training_artifacts`` of their ``policy.json``);
    ``--no-depth-artifacts``: the clean ray-cast image (with its Gaussian noise), as in the paper's
    simulated evaluation."""
    blank_stretches: bool = True
    """Methods with a camera, with their artifacts kept: keep the blank stretches among them (frames
    without a return anywhere, ``blank_frame_prob``); ``--no-blank-stretches``: every other artifact
    stays, so the survival a camera that never goes blank adds is measured alone."""
    zero_action_baseline: bool = True
    """Also evaluate the zero-action policy."""
    terrain_level: int = -1
    """Tile protocol on terrain: put every robot on this level (-1: the random initial levels of training)."""
    robots_from: str = ""
    """Paper protocol: another checkpoint whose training proportions set the world's terrain types and
    the robots per type, in place of the evaluated checkpoint's (a teacher trained on another mix
    measured on its student's worlds); "" (default): the evaluated checkpoint's own."""
    output: str = ""
    """Write the JSON here as well as printing it."""


@check_once
def resolved(cfg: EvalCfg) -> EvalCfg:
    """``cfg`` with the protocol's defaults filled in and every value checked.

    Raises:
        ConfigError: an unknown protocol, or a value out of range (named with what was expected).
    """
    if cfg.protocol not in PROTOCOLS:
        raise ConfigError(f"unknown --protocol {cfg.protocol!r}; expected one of {list(PROTOCOLS)}")
    p = PROTOCOLS[cfg.protocol]
    out = copy.copy(cfg)
    out.num_envs = p.num_envs if cfg.num_envs is None else cfg.num_envs
    out.duration_s = p.duration_s if cfg.duration_s is None else cfg.duration_s
    out.num_seeds = p.num_seeds if cfg.num_seeds is None else cfg.num_seeds
    if isinstance(out.num_envs, bool) or not isinstance(out.num_envs, int) or out.num_envs < 1:
        raise ConfigError(f"num_envs must be an integer >= 1, got {out.num_envs!r}")
    check_env_memory(out.num_envs, "num_envs")
    if not (math.isfinite(out.duration_s) and 0 < out.duration_s <= MAX_DURATION_S):
        raise ConfigError(f"duration_s must be a number of seconds in (0, {MAX_DURATION_S:g}], got {out.duration_s}")
    if isinstance(out.num_seeds, bool) or not isinstance(out.num_seeds, int) or not 1 <= out.num_seeds <= MAX_SEEDS:
        raise ConfigError(f"num_seeds must be an integer in [1, {MAX_SEEDS}], got {out.num_seeds!r}")
    if cfg.friction_combine not in ("", *FRICTION_COMBINES):
        raise ConfigError(
            f"--friction-combine must be one of {list(FRICTION_COMBINES)} (or empty: the checkpoint's), "
            f"got {cfg.friction_combine!r}"
        )
    if cfg.robots_from and cfg.protocol != "paper":
        raise ConfigError(
            f"--robots-from {cfg.robots_from!r} sets the paper protocol's robots per type; expected --protocol paper, "
            f"got {cfg.protocol!r}"
        )
    if cfg.protocol == "paper" and cfg.terrain_level != -1:
        raise ConfigError(
            f"--terrain-level {cfg.terrain_level} is for the tile protocol; the paper protocol fixes its levels "
            "(d = 1/3 and 2/3)"
        )
    return out


MAX_SEEDS = 100
"""Most seeds one evaluation runs."""

T = TypeVar("T")


def filled(value: T | None) -> T:
    """A setting of a :func:`resolved` config (None there means "the protocol's default" before it)."""
    if value is None:
        raise RuntimeError("an EvalCfg setting is still None: the config was not resolved")
    return value


def eval_env_cfg(base: EnvCfg, cfg: EvalCfg, seed: int | None = None) -> EnvCfg:
    """The training env config turned into the evaluation one (for ``seed``, default ``cfg.seed``)."""
    cfg = resolved(cfg)
    base.num_envs = filled(cfg.num_envs)
    base.seed = cfg.seed if seed is None else seed
    base.episode_length_s = filled(cfg.duration_s) + 1.0  # no timeout inside the window
    base.randomization.enabled = cfg.randomize_physics
    if cfg.friction_combine:
        base.randomization.friction_combine = cfg.friction_combine
    if not cfg.depth_artifacts:
        base.depth_camera.artifacts = DepthArtifactsCfg()
    elif not cfg.blank_stretches:
        base.depth_camera.artifacts = replace(base.depth_camera.artifacts, blank_frame_prob=0.0)
    if not cfg.pushes:
        base.randomization.push_interval_s = 0.0
    base.terrain.curriculum = False
    if cfg.protocol == "paper":
        if base.terrain.kind == "flat":
            raise ConfigError(
                "the paper protocol evaluates on terrain, but the checkpoint was trained on flat ground; "
                "expected a checkpoint trained with --env.terrain.kind curriculum (or --protocol tile)"
            )
        base.terrain = paper_terrain_cfg(base.terrain)
    elif cfg.terrain_level != -1:
        if base.terrain.kind == "flat":
            raise ConfigError(
                f"terrain_level {cfg.terrain_level} given, but the checkpoint was trained on flat ground, which has "
                "no levels; expected -1 (the default)"
            )
        if not 0 <= cfg.terrain_level < base.terrain.num_levels:
            raise ConfigError(
                f"terrain_level {cfg.terrain_level} must be -1 (training's initial levels) or in "
                f"[0, {base.terrain.num_levels - 1}]"
            )
    return base


def make_eval_env(base: EnvCfg, cfg: EvalCfg, seed: int | None = None) -> LocomotionEnv:
    """The evaluation env of ``seed``: robots on the protocol's tiles (or on ``cfg.terrain_level``)."""
    proportions = dict(base.terrain.proportions)  # training's shares, before the protocol's world replaces them
    return build_eval_env(eval_env_cfg(base, cfg, seed), cfg, proportions)


def build_eval_env(env_cfg: EnvCfg, cfg: EvalCfg, proportions: dict[str, float]) -> LocomotionEnv:
    """The env of an evaluation config ``env_cfg`` (from :func:`eval_env_cfg`), its robots placed.

    ``proportions`` are the training terrain's shares, which set the paper protocol's robots per type.
    """
    env = LocomotionEnv(env_cfg, device="cpu")
    if cfg.protocol == "paper":
        counts = robot_counts(proportions, filled(resolved(cfg).num_envs))
        columns, levels = paper_placement(counts, env_cfg.terrain.num_levels, env.device)
        env.set_terrain_levels(levels, columns)
    elif cfg.terrain_level >= 0 and env_cfg.terrain.kind != "flat":
        env.place_on_level(cfg.terrain_level)
    return env


def rollout_metrics(env: LocomotionEnv, policy: Policy, duration_s: float) -> dict:
    """Run ``policy`` for ``duration_s``; the protocol's metrics over all robots and per terrain type.

    The run ends early once every robot has fallen (the zero-action reference falls within a second of
    a 100 s run): the metrics are those of the whole window. Where the env reports why each episode
    ends (``extras["termination_causes"]``), ``fell_by_<cause>`` is the share of robots that fell with
    that cause true (a fall can have several: a robot tipping over can be tilted and low at once).
    """
    n, dev = env.num_envs, env.device
    steps = int(round(duration_s / env.dt))
    alive = torch.ones(n, dtype=torch.bool, device=dev)
    survival = torch.full((n,), float(steps), device=dev)
    fell_by: dict[str, torch.Tensor] = {}
    sums = {k: torch.zeros(n, device=dev) for k in ("vel", "yaw", "height")}
    alive_steps = torch.zeros(n, device=dev)
    tc = env.cfg.terrain
    tiles = tc.kind != "flat"
    on_terrain, on_platform = torch.zeros(n, device=dev), torch.zeros(n, device=dev)
    walked_out = torch.zeros(n, dtype=torch.bool, device=dev)
    target = env.cfg.rewards.params.base_height_target_m
    obs = env.get_observations()
    for t in range(steps):
        command = env.commands.clone()  # the command this step is taken under (heading commands update it)
        obs, _, dones, extras = env.step(policy(obs))
        policy.reset(dones)
        # Errors are read before the env resets a fallen robot: step() reports the pre-reset
        # state through its done flags, so only still-alive, not-done robots are counted.
        counted = alive & ~dones
        v_err = torch.linalg.norm(command[:, :2] - env.base_lin_vel_b[:, :2], dim=1)
        sums["vel"] += torch.where(counted, v_err, 0.0)
        sums["yaw"] += torch.where(counted, torch.abs(command[:, 2] - env.base_ang_vel_b[:, 2]), 0.0)
        sums["height"] += torch.where(counted, torch.abs(env.base_height - target), 0.0)
        alive_steps += counted.float()
        if tiles:  # each world is its tile, centred at the origin
            r = env.base_pos_w[:, :2].abs().amax(dim=1)
            on_terrain += (counted & (r <= tc.tile_size_m / 2 - TILE_RIM_M)).float()
            on_platform += (counted & (r <= tc.platform_half_m)).float()
            walked_out |= counted & (r > tc.promote_threshold_m)
        newly_dead = alive & dones
        survival[newly_dead] = float(t + 1)
        for cause, hit in extras.get("termination_causes", {}).items():
            fell_by.setdefault(cause, torch.zeros(n, dtype=torch.bool, device=dev))
            fell_by[cause] |= newly_dead & hit
        alive &= ~dones
        if not alive.any():  # fallen robots stay fallen: no later step can change a metric
            break
    denom = torch.clamp(alive_steps, min=1.0)
    per_env = {
        "lin_vel_error_m_s": sums["vel"] / denom,
        "yaw_rate_error_rad_s": sums["yaw"] / denom,
        "base_height_error_m": sums["height"] / denom,
        "survival_time_s": survival * env.dt,
        "survival_fraction": alive.float(),
        **{f"fell_by_{cause}": hit.float() for cause, hit in fell_by.items()},
    }
    if tiles:
        per_env["walked_out_fraction"] = walked_out.float()

    out: dict = {k: float(v.mean()) for k, v in per_env.items()}
    if tiles:  # shares of all alive robot-time
        time = alive_steps.sum().clamp(min=1.0)
        out["on_terrain_fraction"] = float(on_terrain.sum() / time)
        out["on_platform_fraction"] = float(on_platform.sum() / time)
    types = env.terrain.terrain_type()
    if env.terrain.num_types > 1:
        out["per_terrain_type"] = {}
        for k, name in enumerate(env.terrain.type_names):
            mask = types == k
            if not mask.any():
                continue
            row: dict = {"num_robots": int(mask.sum()), **{m: float(v[mask].mean()) for m, v in per_env.items()}}
            if tiles:
                time = alive_steps[mask].sum().clamp(min=1.0)
                row["on_terrain_fraction"] = float(on_terrain[mask].sum() / time)
                row["on_platform_fraction"] = float(on_platform[mask].sum() / time)
            out["per_terrain_type"][name] = row
    return out


def evaluate(cfg: EvalCfg) -> dict:
    """Evaluate a checkpoint (and the zero-action baseline) under the protocol, seed after seed.

    With one seed, ``policy`` and ``zero_action`` hold that run's metrics; with several they hold
    the means over seeds, ``policy_ci95`` / ``zero_action_ci95`` the 95% half-widths and
    ``policy_per_seed`` / ``zero_action_per_seed`` every run.
    """
    cfg = resolved(cfg)
    torch.set_flush_denormal(True)  # as training: subnormal floats are slow on x86 CPUs
    if cfg.depth not in DEPTH_MODES:
        raise ConfigError(f"--depth must be one of {list(DEPTH_MODES)}, got {cfg.depth!r}")
    train_cfg, data = load_train_cfg(cfg.checkpoint)
    if cfg.depth != "camera" and not train_cfg.env.depth_camera.enabled:
        raise ConfigError(
            f"--depth {cfg.depth!r} is for methods with a camera; checkpoint of method {train_cfg.method!r} has none"
        )
    proportions = protocol_proportions(cfg, train_cfg)
    base = copy.deepcopy(train_cfg.env)
    base.terrain.proportions = dict(proportions)  # the world's types (one column each)
    checked = eval_env_cfg(base, cfg)  # every setting is refused before the first run
    seeds = [cfg.seed + k for k in range(filled(cfg.num_seeds))]
    runs: dict[str, list[dict]] = {"policy": [], "zero_action": []}
    for seed in seeds:
        env_cfg = copy.deepcopy(checked)  # the seed is the only difference between the seeds' envs
        env_cfg.seed = seed
        validate_env_cfg(env_cfg)  # once: the policy's and the zero action's envs are copies of it
        runs["policy"].append(_run(cfg, train_cfg, data, env_cfg, proportions, zero_action=False))
        if cfg.zero_action_baseline:
            runs["zero_action"].append(_run(cfg, train_cfg, data, env_cfg, proportions, zero_action=True))
    result: dict = {
        "checkpoint": cfg.checkpoint,
        "iteration": int(data["iter"]),
        "method": train_cfg.method,
        "protocol": cfg.protocol,
        "seeds": seeds,
    }
    for key, per_seed in runs.items():
        if len(per_seed) == 1:
            result[key] = per_seed[0]
        elif per_seed:
            result[key], result[f"{key}_ci95"] = aggregate_seeds(per_seed)
            result[f"{key}_per_seed"] = per_seed
    result["settings"] = asdict(cfg)
    result["terrain"] = asdict(train_cfg.env.terrain)
    if cfg.protocol == "paper":
        result["eval_terrain"] = asdict(checked.terrain)
        result["robot_counts"] = robot_counts(proportions, filled(cfg.num_envs))
        if cfg.robots_from:
            result["robots_from"] = cfg.robots_from
    result["machine"] = f"{platform.node()} {platform.processor() or platform.machine()}"
    return result


def protocol_proportions(cfg: EvalCfg, train_cfg: TrainCfg) -> dict[str, float]:
    """The terrain shares that set the paper protocol's world and robots per type.

    The evaluated checkpoint's training proportions, or those of ``cfg.robots_from``'s checkpoint.
    The tile types' parameters stay the evaluated checkpoint's either way.
    """
    if not cfg.robots_from:
        return dict(train_cfg.env.terrain.proportions)
    other, _ = load_train_cfg(cfg.robots_from)
    if other.env.terrain.kind == "flat":
        raise ConfigError(
            f"--robots-from {cfg.robots_from!r} was trained on flat ground; expected a checkpoint trained on "
            "the terrain curriculum, whose proportions set the robots per type"
        )
    return dict(other.env.terrain.proportions)


def _run(
    cfg: EvalCfg, train_cfg: TrainCfg, data: dict, env_cfg: EnvCfg, proportions: dict[str, float], zero_action: bool
) -> dict:
    """One rollout of the checkpoint's policy (or of the zero action) in the evaluation env ``env_cfg``.

    ``proportions`` set the paper protocol's robots per type.
    """
    env = build_eval_env(copy.deepcopy(env_cfg), cfg, proportions)
    try:
        if cfg.depth == "flat" and not zero_action:
            show_flat_ground(env)
        if zero_action:
            policy: Policy = zero_policy(env)
        else:
            policy = load_policy(data, train_cfg, env)
            if cfg.depth == "far":
                policy = _FarDepth(policy)
        return rollout_metrics(env, policy, filled(cfg.duration_s))
    finally:
        env.close()


DEPTH_MODES = ("camera", "far", "flat")
"""What the depth input of a method with a camera is during an evaluation."""


def show_flat_ground(env: LocomotionEnv) -> None:
    """Make the env's camera see flat ground: the plane at the ground height under each base, every frame.

    The camera's pipeline (refresh, latency, noise, legs, clipping) is unchanged; the current frames
    are captured anew so the first observation already shows the plane.
    """
    terrain, camera = env.terrain, env.camera
    if camera is None:
        raise ConfigError("--depth flat needs an env with the depth camera")

    def ground_under(base_pos_w: torch.Tensor, env_ids: torch.Tensor | None) -> torch.Tensor:
        return terrain.height(base_pos_w[:, None, :2], env_ids)[:, 0]

    camera.flat_ground = ground_under
    ids = torch.arange(env.num_envs, device=env.device)
    camera.refresh(ids, terrain.mesh_index(), env.base_pos_w, env.base_quat)


class _FarDepth:
    """A policy whose depth input is replaced by the far clip everywhere (normalized +0.5)."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy

    def __call__(self, obs):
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
    print(summary_line(result), file=sys.stderr)  # stdout stays one JSON document
    return 0


def summary_line(result: dict) -> str:
    """One line of an eval's headline figures (the policy's mean over seeds, with 95% half-widths if any)."""
    p, ci = result["policy"], result.get("policy_ci95", {})

    def fig(key: str, fmt: str) -> str:
        return format(p[key], fmt) + (f" +- {format(ci[key], fmt)}" if key in ci else "")

    seeds = result.get("seeds", [])
    return (
        f"summary: survival {fig('survival_time_s', '.1f')} s, velocity error {fig('lin_vel_error_m_s', '.3f')} m/s, "
        f"height error {fig('base_height_error_m', '.4f')} m ({result.get('method', '?')}, iteration "
        f"{result.get('iteration', '?')}, {len(seeds) or 1} seed(s))"
    )


EVAL_JSON_KEYS = ("checkpoint", "iteration", "policy", "settings")
"""Top-level keys of every eval JSON: ``--output`` overwrites only files that hold them."""
