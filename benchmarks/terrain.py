"""Cost of the terrain: generation, compile, physics and height-map throughput against flat ground.

Run:  python benchmarks/terrain.py [--envs 1024] [--out results/terrain_bench.json]

Measures, in one process: generation time of the default 10 x 20 world; compile time of the
MuJoCo scene with the terrain geometry; raw physics (mujoco.rollout, zero actions) and full-env
(random actions, with resets and curriculum moves) policy steps/s at ``--envs`` envs on flat
ground and on the curriculum; height-map points/s of the exact query; the same two rates per
terrain type (worlds of one type) at ``--per-type-envs`` envs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import torch

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.sim import build_scene
from vmts.terrain import TERRAIN_TYPES, TerrainCfg, TileTerrain
from vmts.terrain.generator import generate_tiles


def steps_per_s(fn, n_envs: int, seconds: float) -> float:
    fn()
    count, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        count += 1
    return count * n_envs / (time.perf_counter() - t0)


def measure(env_cfg: EnvCfg, seconds: float) -> tuple[LocomotionEnv, dict]:
    """Build an env; raw physics (zero actions, no resets) and full env (random actions) policy steps/s."""
    n = env_cfg.num_envs
    t0 = time.perf_counter()
    env = LocomotionEnv(env_cfg)
    build_s = time.perf_counter() - t0
    actions = torch.randn(n, 6, generator=torch.Generator().manual_seed(0)) * 0.5
    zeros = torch.zeros(n, 6)
    raw = steps_per_s(lambda e=env, a=zeros: e.sim.step(a), n, seconds)
    full = steps_per_s(lambda e=env, a=actions: e.step(a), n, seconds)
    row = {
        "env_build_s": round(build_s, 2),
        "raw_physics_policy_steps_per_s": round(raw),
        "env_policy_steps_per_s": round(full),
    }
    return env, row


def row_text(row: dict) -> str:
    """One line of a measured row."""
    return (
        f"build {row['env_build_s']:5.2f} s | raw physics {row['raw_physics_policy_steps_per_s']:8.0f} | "
        f"full env {row['env_policy_steps_per_s']:8.0f} policy steps/s"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=1024)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--per-type-envs", type=int, default=512, help="envs of the per-type rows (0: skip them)")
    ap.add_argument("--out", default="results/terrain_bench.json")
    args = ap.parse_args()
    machine = {
        "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
    }
    print(f"machine: {machine}")
    cfg = TerrainCfg(kind="curriculum")
    t0 = time.perf_counter()
    generate_tiles(cfg)
    gen_s = time.perf_counter() - t0
    terrain = TileTerrain(cfg, args.envs, "cpu", torch.Generator().manual_seed(0))
    t0 = time.perf_counter()
    build_scene(terrain)
    compile_s = time.perf_counter() - t0
    print(f"generation of {cfg.num_levels} x {cfg.num_cols} tiles: {gen_s:.2f} s; scene compile: {compile_s:.3f} s")

    rows = {}
    for kind in ("flat", "curriculum"):
        env_cfg = EnvCfg(num_envs=args.envs, seed=0)
        env_cfg.terrain.kind = kind
        env, row = measure(env_cfg, args.seconds)
        rows[kind] = row
        print(f"{kind:12s}: {row_text(row)}")
        if kind == "curriculum":
            pts = torch.rand(args.envs, 121, 2) * 8 - 4
            hq = steps_per_s(lambda e=env, p=pts: e.terrain.height(p), args.envs * 121, args.seconds)
            rows["height_query_points_per_s"] = round(hq)
            print(f"height query: {hq / 1e6:.1f} M points/s ({args.envs} envs x 121 points per call)")
        env.close()
    if args.per_type_envs > 0:
        rows["per_type"] = {}
        print(f"per terrain type ({args.per_type_envs} envs, curriculum levels 0-5, one type per world):")
        for name in TERRAIN_TYPES:
            env_cfg = EnvCfg(num_envs=args.per_type_envs, seed=0)
            env_cfg.terrain.kind = "curriculum"
            env_cfg.terrain.proportions = {name: 1.0}
            env, row = measure(env_cfg, args.seconds)
            env.close()
            rows["per_type"][name] = row
            print(f"  {name:12s}: {row_text(row)}")
    ratio = rows["curriculum"]["env_policy_steps_per_s"] / rows["flat"]["env_policy_steps_per_s"]
    raw_ratio = rows["curriculum"]["raw_physics_policy_steps_per_s"] / rows["flat"]["raw_physics_policy_steps_per_s"]
    print(f"terrain env keeps {100 * ratio:.1f}% of the flat env's throughput (raw physics: {100 * raw_ratio:.1f}%)")
    out = {
        "settings": {
            "num_envs": args.envs,
            "per_type_envs": args.per_type_envs,
            "seconds": args.seconds,
            "world": [cfg.num_levels, cfg.num_cols],
            "tile_m": cfg.tile_size_m,
        },
        "machine": machine,
        "generation_s": round(gen_s, 3),
        "compile_s": round(compile_s, 4),
        **rows,
        "terrain_over_flat_env": round(ratio, 3),
        "terrain_over_flat_physics": round(raw_ratio, 3),
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
