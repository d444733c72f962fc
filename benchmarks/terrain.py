"""Cost of the terrain: generation, compile, physics and height-map throughput against flat ground.

Run:  python benchmarks/terrain.py [--envs 1024] [--policy CHECKPOINT] [--no-per-type]

Measures, in one process: generation time of the default 10 x 20 world; compile time of the
MuJoCo scene with the terrain geometry; height-map points/s of the exact query; and, on flat
ground, on the curriculum and on worlds of a single terrain type, the env's policy steps/s (the
whole ``env.step``: physics, resets, curriculum moves, rewards, observations incl. the height
map) and the physics part of it (``mujoco.rollout``) in two regimes:

- ``random``: fixed random actions (N(0, 0.5)); robots fall within about a second and are reset,
  a stress test of resets and of fallen robots' contacts;
- ``policy``: the actions of a trained blind terrain policy (``--policy``, default: the newest
  checkpoint in ``results/terrain_blind``), robots walking on the terrain as during training
  (only ``env.step`` is timed, not the network).

Robots start on curriculum levels 0-5 and move with the curriculum as in training.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import torch

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.evaluation.policy import load_policy, load_train_cfg
from vmts.measurements import default_out, write_results
from vmts.sim import build_scene
from vmts.terrain import TERRAIN_TYPES, TerrainCfg, TileTerrain
from vmts.terrain.generator import generate_tiles


def steps_per_s(fn, n: int, seconds: float) -> float:
    """Calls of ``fn`` per second times n, over ``seconds`` after one warm-up call."""
    fn()
    count, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        count += 1
    return count * n / (time.perf_counter() - t0)


def run_regime(env: LocomotionEnv, act, seconds: float, warmup_steps: int = 25) -> tuple[float, float]:
    """(env, physics) policy steps/s of ``env.step(act(obs))``, timing env.step and its rollout only."""
    physics_s = 0.0
    sim_step = env.sim.step

    def timed_sim_step(*a, **kw):
        nonlocal physics_s
        t = time.perf_counter()
        out = sim_step(*a, **kw)
        physics_s += time.perf_counter() - t
        return out

    obs = env.get_observations()
    for _ in range(warmup_steps):
        obs = env.step(act(obs))[0]
    env.sim.step = timed_sim_step
    env_s, steps, t_end = 0.0, 0, time.perf_counter() + seconds
    while time.perf_counter() < t_end:
        a = act(obs)
        t = time.perf_counter()
        obs = env.step(a)[0]
        env_s += time.perf_counter() - t
        steps += 1
    env.sim.step = sim_step
    n = env.num_envs * steps
    return n / env_s, n / physics_s


def measure(env_cfg: EnvCfg, seconds: float, checkpoint: str) -> tuple[LocomotionEnv, dict]:
    """Build an env and measure both regimes (the policy one only with a checkpoint)."""
    n = env_cfg.num_envs
    t0 = time.perf_counter()
    env = LocomotionEnv(env_cfg)
    row: dict = {"env_build_s": round(time.perf_counter() - t0, 2)}
    random_actions = torch.randn(n, 6, generator=torch.Generator().manual_seed(0)) * 0.5
    regimes: dict[str, Callable] = {"random": lambda obs: random_actions}  # obs -> actions
    if checkpoint:
        train_cfg, data = load_train_cfg(checkpoint)
        regimes["policy"] = load_policy(data, train_cfg, env)
    for name, act in regimes.items():
        full, physics = run_regime(env, act, seconds)
        row[name] = {"env_steps_per_s": round(full), "physics_steps_per_s": round(physics)}
    return env, row


def row_text(row: dict) -> str:
    """One line of a measured row."""
    parts = [f"build {row['env_build_s']:5.2f} s"]
    for name in ("random", "policy"):
        if name in row:
            r = row[name]
            parts.append(f"{name}: env {r['env_steps_per_s']:6.0f} physics {r['physics_steps_per_s']:6.0f}")
    return " | ".join(parts)


def newest_checkpoint(folder: str) -> str:
    """The model_<iteration>.pt of a folder with the highest iteration ('' if there is none)."""
    found = sorted(Path(folder).glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    return str(found[-1]) if found else ""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=1024)
    ap.add_argument("--seconds", type=float, default=5.0, help="timed seconds per regime and world")
    ap.add_argument("--policy", default=newest_checkpoint("results/terrain_blind"), help="checkpoint ('' = none)")
    ap.add_argument("--per-type", action=argparse.BooleanOptionalAction, default=True, help="rows per terrain type")
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    if args.policy and not Path(args.policy).is_file():
        ap.error(f"--policy {args.policy!r} is not a file (pass --policy '' to skip the policy regime)")
    print(f"settings: {args.envs} envs, {args.seconds} s per regime, policy {args.policy or 'none'}")
    cfg = TerrainCfg(kind="curriculum")
    t0 = time.perf_counter()
    generate_tiles(cfg)
    gen_s = time.perf_counter() - t0
    terrain = TileTerrain(cfg, args.envs, "cpu", torch.Generator().manual_seed(0))
    t0 = time.perf_counter()
    build_scene(terrain)
    compile_s = time.perf_counter() - t0
    print(f"generation of {cfg.num_levels} x {cfg.num_cols} tiles: {gen_s:.2f} s; scene compile: {compile_s:.3f} s")
    pts = torch.rand(args.envs, 121, 2) * 8 - 4
    hq = steps_per_s(lambda: terrain.height(pts), args.envs * 121, args.seconds)
    print(f"height query: {hq / 1e6:.1f} M points/s ({args.envs} envs x 121 points per call)")
    print("policy steps/s (env = the whole env.step, physics = its mujoco.rollout):")

    worlds: dict[str, dict[str, float] | None] = {"flat": None, "curriculum": None}
    if args.per_type:
        worlds.update({name: {name: 1.0} for name in TERRAIN_TYPES})
    rows = {}
    for name, proportions in worlds.items():
        env_cfg = EnvCfg(num_envs=args.envs, seed=0)
        env_cfg.terrain.kind = "flat" if name == "flat" else "curriculum"
        if proportions is not None:
            env_cfg.terrain.proportions = proportions
        env, rows[name] = measure(env_cfg, args.seconds, args.policy)
        env.close()
        print(f"  {name:12s}: {row_text(rows[name])}")
    ratios = {
        f"{regime}_{part}": round(rows["curriculum"][regime][key] / rows["flat"][regime][key], 3)
        for regime in ("random", "policy")
        if regime in rows["flat"]
        for part, key in (("env", "env_steps_per_s"), ("physics", "physics_steps_per_s"))
    }
    for key, value in ratios.items():
        print(f"curriculum / flat, {key.replace('_', ' ')}: {100 * value:.1f}%")
    settings = {
        "num_envs": args.envs,
        "seconds": args.seconds,
        "policy": args.policy,
        "world": [cfg.num_levels, cfg.num_cols],
        "tile_m": cfg.tile_size_m,
    }
    write_results(
        args.out,
        settings,
        generation_s=round(gen_s, 3),
        compile_s=round(compile_s, 4),
        height_query_points_per_s=round(hq),
        worlds=rows,
        terrain_over_flat=ratios,
    )


if __name__ == "__main__":
    main()
