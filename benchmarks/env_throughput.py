"""Policy steps/s of the full env against raw MuJoCo stepping, memory per env, and training samples/s.

Run:  python benchmarks/env_throughput.py [--envs 256 1024 4096] [--train-iters 8] [--out results/...json]

For each env count it measures, in the same process:
- raw: ``mujoco.rollout`` stepping the same per-env models with the same decimation (4) and
  threads, zero controls, no env logic: the ceiling of the CPU backend;
- env: ``LocomotionEnv.step`` with random actions, every one of the 26 reward terms active and
  all observation groups computed;
- memory per env: resident-set growth of building the env, divided by the env count.
Then it trains for a few PPO iterations at 1024 envs (collection + update) with the CPU preset's
networks and with the field's [512, 256, 128] networks and reports samples/s end to end.
"""

from __future__ import annotations

import argparse
import csv
import gc
import os
import time

import mujoco
import numpy as np
import torch
from mujoco import rollout

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.envs.rewards import REWARD_TERMS
from vmts.measurements import default_out, write_results
from vmts.training.config import preset
from vmts.training.runner import Trainer


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def all_terms_cfg(n: int) -> EnvCfg:
    cfg = EnvCfg(num_envs=n, seed=0)
    cfg.rewards.reward_set = "paper"
    cfg.rewards.weights = {k: -1.0 for k in REWARD_TERMS if k in ("termination", "base_height_sq")}
    return cfg


def bench_raw(env: LocomotionEnv, steps: int) -> float:
    """Policy steps/s of one ``mujoco.rollout`` call over the env's own models and states (flat ground)."""
    sim, n = env.sim, env.num_envs
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    models = [sim.model_of(i) for i in range(n)]
    size = mujoco.mj_stateSize(models[0], spec)
    state = np.zeros((n, size))
    for i in range(n):
        mujoco.mj_getState(models[i], sim.data_of(i), state[i], spec)
    threads = os.cpu_count() or 1
    datas = [mujoco.MjData(models[0]) for _ in range(threads)]
    ctrl = np.zeros((n, sim.decimation, models[0].nu))
    out_s = np.zeros((n, sim.decimation, size))
    out_d = np.zeros((n, sim.decimation, models[0].nsensordata))
    with rollout.Rollout(nthread=threads) as pool:

        def step() -> None:
            pool.rollout(
                models, datas, state, ctrl, skip_checks=True, nstep=sim.decimation, state=out_s, sensordata=out_d
            )

        step()  # warm-up
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
            state[:] = out_s[:, -1]
        dt = time.perf_counter() - t0
    return steps * env.num_envs / dt


def bench_env(env: LocomotionEnv, steps: int) -> float:
    g = torch.Generator().manual_seed(0)
    actions = [torch.randn(env.num_envs, 6, generator=g) * 0.5 for _ in range(8)]
    env.step(actions[0])
    t0 = time.perf_counter()
    for i in range(steps):
        env.step(actions[i % 8])
    return steps * env.num_envs / (time.perf_counter() - t0)


def bench_training(hidden: tuple[int, ...], iters: int) -> dict:
    cfg = preset("cpu")
    cfg.actor_hidden_dims = cfg.critic_hidden_dims = hidden
    cfg.max_iterations = iters
    cfg.log_root = "/tmp/vmts_bench_logs"
    trainer = Trainer(cfg)
    trainer.learn()
    trainer.close()
    with open(trainer.run_dir / "metrics.csv") as f:
        rows = list(csv.DictReader(f))[2:]  # skip warm-up
    collect = float(np.mean([float(r["collect_s"]) for r in rows]))
    learn = float(np.mean([float(r["learn_s"]) for r in rows]))
    n = cfg.env.num_envs * cfg.num_steps_per_env
    return {
        "hidden_dims": list(hidden),
        "num_envs": cfg.env.num_envs,
        "samples_per_iteration": n,
        "collect_s": round(collect, 3),
        "update_s": round(learn, 3),
        "update_fraction": round(learn / (collect + learn), 3),
        "samples_per_s": round(n / (collect + learn)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, nargs="+", default=[256, 1024, 4096])
    ap.add_argument("--seconds", type=float, default=4.0, help="target wall time per measurement")
    ap.add_argument("--train-iters", type=int, default=8, help="PPO iterations per network size (>= 3)")
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    if args.train_iters < 3:
        ap.error(f"--train-iters must be >= 3 (the first 2 iterations are warm-up), got {args.train_iters}")

    results = []
    for n in args.envs:
        gc.collect()
        before = rss_mb()
        env = LocomotionEnv(all_terms_cfg(n))
        mem = (rss_mb() - before) / n
        steps = max(20, int(args.seconds * 30000 / n))
        raw = bench_raw(env, steps)
        full = bench_env(env, steps)
        env.close()
        row = {
            "num_envs": n,
            "raw_mujoco_policy_steps_per_s": round(raw),
            "env_policy_steps_per_s": round(full),
            "env_over_raw": round(full / raw, 3),
            "memory_per_env_kb": round(mem * 1024, 1),
            "policy_steps_measured": steps,
        }
        results.append(row)
        print(
            f"{n:5d} envs | raw MuJoCo {raw:8.0f} policy steps/s | full env {full:8.0f} "
            f"({100 * full / raw:5.1f}% of raw) | {mem * 1024:6.1f} KB/env"
        )
        del env
    training = []
    for hidden in ((128, 128), (512, 256, 128)):
        t = bench_training(hidden, args.train_iters)
        training.append(t)
        print(
            f"training 1024 envs, MLP {hidden}: {t['samples_per_s']} samples/s "
            f"(collect {t['collect_s']} s + update {t['update_s']} s per iteration, "
            f"update {100 * t['update_fraction']:.0f}%)"
        )
    settings = {"decimation": 4, "sim_dt_s": 0.005, "reward_terms": len(REWARD_TERMS), "train_iters": args.train_iters}
    write_results(args.out, settings, env=results, training=training)


if __name__ == "__main__":
    main()
