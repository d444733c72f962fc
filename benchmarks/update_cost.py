"""What one PPO minibatch step of a method's networks costs, eagerly and under ``torch.compile``.

Run:  python benchmarks/update_cost.py [--methods vmts_teacher ts_teacher blind] [--batch 6144] [--reps 20]
          [--no-compile] [--out results/update_cost.json]

For each method it builds the CPU-terrain preset's actor and critic (the networks ``vmts train
--preset cpu_terrain --method M`` trains), feeds them one minibatch of the preset's size (1024 robots
x 24 steps / 4 minibatches = 6144 samples, observations of a real env repeated with noise) and times
what PPO's update does per minibatch: the actor's Gaussian and log-probability, the critic's value,
a loss, backward and one Adam step. It reports the mean milliseconds per minibatch and the
multiply-adds per sample of the linear layers (actor + critic; an upper bound: the MoE gate's key and
value projections of its 4 expert tokens run once per batch, not per sample), and, unless ``--no-compile``, the
same with the actor's and critic's MLPs and the teacher's encoder compiled in place
(``nn.Module.compile``), with the compile time. A PPO iteration of the preset runs 20 such steps.
"""

from __future__ import annotations

import argparse
import json
import time

import torch
from torch import nn

from vmts.envs.locomotion import LocomotionEnv
from vmts.measurements import default_out, write_results
from vmts.policies.experts import ExpertLinear
from vmts.training.config import preset
from vmts.training.methods import METHODS, apply_method
from vmts.training.runner import build_algorithm_for


def linear_macs(*modules: nn.Module) -> int:
    """Multiply-adds per sample of every linear layer (and batched expert layer) of ``modules``."""
    total = 0
    for m in modules:
        for layer in m.modules():
            if isinstance(layer, nn.Linear):
                total += layer.in_features * layer.out_features
            elif isinstance(layer, ExpertLinear):
                total += layer.weight.numel()
    return total


def minibatch_step(alg, obs, actions: torch.Tensor) -> None:
    """One PPO-like step: log-probability of ``actions``, value, a loss, backward, Adam."""
    alg.actor(obs, stochastic_output=True)
    log_prob = alg.actor.get_output_log_prob(actions)
    values = alg.critic(obs)
    loss = -log_prob.mean() + values.pow(2).mean() - 0.01 * alg.actor.output_entropy.mean()
    alg.optimizer.zero_grad()
    loss.backward()
    alg.optimizer.step()


def timed(alg, obs, actions: torch.Tensor, reps: int) -> float:
    """Mean seconds of ``reps`` minibatch steps, after 3 warm-up steps."""
    for _ in range(3):
        minibatch_step(alg, obs, actions)
    t0 = time.perf_counter()
    for _ in range(reps):
        minibatch_step(alg, obs, actions)
    return (time.perf_counter() - t0) / reps


def measure(method: str, batch: int, reps: int, compile_too: bool) -> dict:
    cfg = preset("cpu_terrain")
    cfg.method = method
    cfg = apply_method(cfg)
    cfg.env.num_envs = 16
    env = LocomotionEnv(cfg.env)
    try:
        alg = build_algorithm_for(env, cfg)
        small = env.get_observations()
        g = torch.Generator().manual_seed(0)
        reps_per = -(-batch // small.batch_size[0])
        obs = small.repeat(reps_per)[:batch]
        obs = obs.apply(lambda t: t + 0.01 * torch.randn(t.shape, generator=g))
        actions = torch.randn(batch, env.num_actions, generator=g)
        alg.train_mode()
        row = {
            "method": method,
            "macs_per_sample": linear_macs(alg.actor, alg.critic),
            "eager_ms": round(1e3 * timed(alg, obs, actions, reps), 1),
        }
        if compile_too:
            parts = [alg.actor.mlp, alg.critic.mlp] + ([alg.actor.encoder] if hasattr(alg.actor, "encoder") else [])
            for part in parts:
                part.compile()
            t0 = time.perf_counter()
            minibatch_step(alg, obs, actions)
            row["compile_s"] = round(time.perf_counter() - t0, 1)
            row["compiled_ms"] = round(1e3 * timed(alg, obs, actions, reps), 1)
            row["compiled_over_eager"] = round(row["compiled_ms"] / row["eager_ms"], 3)
        return row
    finally:
        env.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--methods", nargs="+", default=["vmts_teacher", "ts_teacher", "blind"])
    ap.add_argument("--batch", type=int, default=6144)
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--no-compile", action="store_true")
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    unknown = [m for m in args.methods if m not in METHODS or METHODS[m].depth_frames or METHODS[m].is_student]
    if unknown:
        raise SystemExit(f"unknown or camera --methods {unknown}; expected camera-free RL methods of {sorted(METHODS)}")
    if args.batch < 1 or args.reps < 1:
        raise SystemExit(f"--batch and --reps must be >= 1, got {args.batch}, {args.reps}")
    torch.manual_seed(0)
    rows = []
    for m in args.methods:
        r = measure(m, args.batch, args.reps, not args.no_compile)
        rows.append(r)
        print(json.dumps(r), flush=True)
    settings = {"batch": args.batch, "reps": args.reps, "preset": "cpu_terrain", "compile": not args.no_compile}
    write_results(args.out, settings, methods=rows)


if __name__ == "__main__":
    main()
