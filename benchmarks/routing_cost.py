"""What the gate's routing terms cost in the VMTS teacher's PPO update.

Run:  python benchmarks/routing_cost.py [--batch 6144] [--reps 20] [--rounds 3]
          [--out results/teachers/routing/routing_cost.json]

It builds the CPU-terrain preset's VMTS teacher (``vmts train --preset cpu_terrain --method
vmts_teacher``) once per setting below, and times one PPO-like mini-batch step of it
(``update_cost.minibatch_step``: log-probability, value, loss, backward, Adam) on the same batch
of real observations:

- ``none``: no load-balancing term, no mutual-information term, no category prior (the gate of main
  before routing);
- ``prior``: the category prior only;
- ``balance``: the load-balancing term only;
- ``routed``: the default, all three.

The settings are measured in turns, ``--rounds`` times (the machine's speed drifts from minute to
minute), and reported as the range over rounds of milliseconds per mini-batch and per iteration (the
preset's 5 epochs x 4 mini-batches), with the TS teacher beside them for scale.
"""

from __future__ import annotations

import argparse
import json

import torch
from update_cost import timed

from vmts.envs.locomotion import LocomotionEnv
from vmts.measurements import default_out, write_results
from vmts.training.config import preset
from vmts.training.methods import apply_method
from vmts.training.runner import build_algorithm_for

SETTINGS: dict[str, dict[str, float]] = {
    "none": {"load_balance_coef": 0.0, "routing_coef": 0.0, "category_prior_std": 0.0},
    "prior": {"load_balance_coef": 0.0, "routing_coef": 0.0, "category_prior_std": 1.0},
    "balance": {"load_balance_coef": 0.5, "routing_coef": 0.0, "category_prior_std": 0.0},
    "routed": {},
}
"""Teacher settings measured (``routed``: the defaults of ``TeacherCfg``)."""


def build(method: str, teacher: dict[str, float], env: LocomotionEnv):
    """The preset's algorithm for ``method`` with ``teacher`` overrides, on ``env``."""
    cfg = preset("cpu_terrain")
    cfg.method = method
    for k, v in teacher.items():
        setattr(cfg.teacher, k, v)
    cfg = apply_method(cfg)
    cfg.env.num_envs = env.num_envs
    alg = build_algorithm_for(env, cfg)
    alg.train_mode()
    return alg


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=6144)
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    if min(args.batch, args.reps, args.rounds) < 1:
        raise SystemExit(f"--batch, --reps and --rounds must be >= 1, got {args.batch}, {args.reps}, {args.rounds}")
    torch.manual_seed(0)
    cfg = preset("cpu_terrain")
    cfg.method = "vmts_teacher"
    cfg = apply_method(cfg)
    cfg.env.num_envs = 64
    env = LocomotionEnv(cfg.env)
    try:
        small = env.get_observations()
        g = torch.Generator().manual_seed(0)
        obs = small.repeat(-(-args.batch // small.batch_size[0]))[: args.batch]
        obs = obs.apply(lambda t: t + 0.01 * torch.randn(t.shape, generator=g))
        actions = torch.randn(args.batch, env.num_actions, generator=g)
        algs = {name: build("vmts_teacher", teacher, env) for name, teacher in SETTINGS.items()}
        algs["ts_teacher"] = build("ts_teacher", {}, env)
        ms: dict[str, list[float]] = {name: [] for name in algs}
        for r in range(args.rounds):
            order = list(algs) if r % 2 == 0 else list(reversed(algs))
            for name in order:
                ms[name].append(1e3 * timed(algs[name], obs, actions, args.reps))
            print(json.dumps({"round": r, **{k: round(v[-1], 1) for k, v in ms.items()}}), flush=True)
    finally:
        env.close()
    per_iteration = cfg.ppo.num_learning_epochs * cfg.ppo.num_mini_batches
    rows = []
    for name, values in ms.items():
        row = {
            "setting": name,
            "ms_per_minibatch": [round(min(values), 1), round(max(values), 1)],
            "ms_per_iteration": [round(per_iteration * min(values)), round(per_iteration * max(values))],
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    settings = {"batch": args.batch, "reps": args.reps, "rounds": args.rounds, "preset": "cpu_terrain"}
    write_results(args.out, settings, settings_measured=SETTINGS, rows=rows)


if __name__ == "__main__":
    main()
