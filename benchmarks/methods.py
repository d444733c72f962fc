"""Training samples/s of each method's model at 1024 envs on the terrain curriculum, in one run.

Run:  python benchmarks/methods.py [--envs 1024] [--iters 6] [--methods blind ts_teacher vmts_teacher]
      python benchmarks/methods.py --methods pie pie:single_steps --envs 256 --out results/pie_bench.json

For each method it builds the CPU-terrain preset's trainer (same env, same critic, the method's
actor), runs ``--iters`` PPO iterations (after one warm-up iteration) and reports the mean
collection time (env steps + acting), update time, samples/s end to end and the actor's parameter
count: the cost of the mixture of experts against the plain teacher and Blind. ``pie:single_steps``
is PIE with rsl_rl's shuffle of single steps instead of camera-frame blocks (``--pie.frame-blocks
False``), the cost that the blocks save. All methods run in
the same process, one after another, so their ratios are comparable; absolute figures on a shared
2-core machine vary by ~10% between runs.
"""

from __future__ import annotations

import argparse

from training_rate import timed_training

from vmts.measurements import default_out, write_results
from vmts.training.config import preset
from vmts.training.methods import METHODS

VARIANTS = {"pie:single_steps": ("pie", {"frame_blocks": False})}
"""Benchmark names that are a method with other PIE settings: name -> (method, PIECfg fields)."""


def measure(name: str, envs: int, iters: int) -> dict:
    method, pie = VARIANTS.get(name, (name, {}))
    cfg = preset("cpu_terrain")
    cfg.method = method
    cfg.env.num_envs = envs
    for field, value in pie.items():
        setattr(cfg.pie, field, value)
    rate, t = timed_training(cfg, iters)
    actor = t.alg.get_policy()
    return {"method": name, **rate, "actor_parameters": sum(p.numel() for p in actor.parameters())}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--envs", type=int, default=1024)
    ap.add_argument("--iters", type=int, default=6)
    # the camera-free RL methods by default; PIE (a depth image per robot) with: --methods pie --envs 256
    ap.add_argument("--methods", nargs="+", default=[n for n, m in METHODS.items() if not m.depth_frames])
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    unknown = [m for m in args.methods if m not in METHODS and m not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown --methods {unknown}; expected names of {sorted(METHODS) + sorted(VARIANTS)}")
    if args.iters < 1:
        raise SystemExit(f"--iters must be >= 1, got {args.iters}")
    rows = []
    for m in args.methods:
        r = measure(m, args.envs, args.iters)
        rows.append(r)
        print(
            f"{m:14s} collect {r['collect_s']:.2f} s  update {r['update_s']:.2f} s  "
            f"{r['samples_per_s']:6d} samples/s  actor {r['actor_parameters']} params",
            flush=True,
        )
    base = rows[0]["samples_per_s"]
    for r in rows:
        r["samples_per_s_over_first"] = round(r["samples_per_s"] / base, 3)
    settings = {"num_envs": args.envs, "steps_per_env": 24, "iters": args.iters, "preset": "cpu_terrain"}
    write_results(args.out, settings, methods=rows)


if __name__ == "__main__":
    main()
