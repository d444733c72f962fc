"""Cost of the terrain: generation, compile, physics and height-map throughput against flat ground.

Run:  python benchmarks/terrain.py [--envs 1024] [--out results/terrain_bench.json]

Measures, in one process: generation time of the default 10 x 20 world; compile time of the
MuJoCo scene with the terrain geometry; raw physics (mujoco.rollout) and full-env policy steps/s
at ``--envs`` envs on flat ground and on the curriculum; height-map points/s of the exact query.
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
from vmts.terrain import TerrainCfg, TileTerrain
from vmts.terrain.generator import generate_tiles


def steps_per_s(fn, n_envs: int, seconds: float) -> float:
    fn()
    count, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        count += 1
    return count * n_envs / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=1024)
    ap.add_argument("--seconds", type=float, default=5.0)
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
        t0 = time.perf_counter()
        env = LocomotionEnv(env_cfg)
        build_s = time.perf_counter() - t0
        g = torch.Generator().manual_seed(0)
        actions = torch.randn(args.envs, 6, generator=g) * 0.5
        zeros = torch.zeros(args.envs, 6)
        raw = steps_per_s(lambda e=env, a=zeros: e.sim.step(a), args.envs, args.seconds)
        full = steps_per_s(lambda e=env, a=actions: e.step(a), args.envs, args.seconds)
        rows[kind] = {
            "env_build_s": round(build_s, 2),
            "raw_physics_policy_steps_per_s": round(raw),
            "env_policy_steps_per_s": round(full),
        }
        print(f"{kind:10s}: build {build_s:5.2f} s | raw physics {raw:8.0f} | full env {full:8.0f} policy steps/s")
        if kind == "curriculum":
            pts = torch.rand(args.envs, 121, 2) * 8 - 4
            hq = steps_per_s(lambda e=env, p=pts: e.terrain.height(p), args.envs * 121, args.seconds)
            rows["height_query_points_per_s"] = round(hq)
            print(f"height query: {hq / 1e6:.1f} M points/s ({args.envs} envs x 121 points per call)")
        env.close()
    ratio = rows["curriculum"]["env_policy_steps_per_s"] / rows["flat"]["env_policy_steps_per_s"]
    raw_ratio = rows["curriculum"]["raw_physics_policy_steps_per_s"] / rows["flat"]["raw_physics_policy_steps_per_s"]
    print(f"terrain env keeps {100 * ratio:.1f}% of the flat env's throughput (raw physics: {100 * raw_ratio:.1f}%)")
    out = {
        "settings": {
            "num_envs": args.envs,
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
