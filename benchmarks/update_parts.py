"""What parts of the quick start's PPO update cost alone: the critic's height-map columns, and the optimizer.

Run:  python benchmarks/update_parts.py [--steps 40] [--repeats 3] [--out results/training_loop/update_parts.json]

Measures, on this machine's torch threads and in one process:
- one PPO mini-batch step (forward, mean-square loss, backward, Adam) of the quick start's [128, 128]
  ELU critic on 6144 samples, with the paper's 163 critic inputs (o_t 29 + o_p 13 + the 11 x 11 height
  map) and with 42 (the same without the map): what the privileged critic's height map costs;
- one Adam step over the actor's and critic's parameters, rsl_rl's default (single-tensor), foreach
  and fused.
Each figure is the mean over ``--steps`` steps after 5 warm-up steps; the repeats give the range.
"""

from __future__ import annotations

import argparse
import time

import torch
from torch import nn

from vmts.measurements import default_out, write_results


def mlp(inputs: int, outputs: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, 128), nn.ELU(), nn.Linear(128, 128), nn.ELU(), nn.Linear(128, outputs))


def timed(step, steps: int) -> float:
    for _ in range(5):
        step()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return (time.perf_counter() - t0) / steps * 1e3


def critic_step_ms(inputs: int, steps: int) -> float:
    torch.manual_seed(0)
    critic, x, y = mlp(inputs, 1), torch.randn(6144, inputs), torch.randn(6144, 1)
    opt = torch.optim.Adam(critic.parameters(), lr=1e-3)

    def step() -> None:
        loss = (critic(x) - y).square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    return timed(step, steps)


def adam_step_ms(kind: str, steps: int) -> float:
    params = [*mlp(29, 6).parameters(), *mlp(163, 1).parameters()]
    for p in params:
        p.grad = torch.randn_like(p)
    options = {"default": {}, "foreach": {"foreach": True}, "fused": {"fused": True}}[kind]
    opt = torch.optim.Adam(params, lr=1e-3, **options)
    return timed(opt.step, steps * 5)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    if args.steps < 1 or args.repeats < 1:
        ap.error(f"--steps and --repeats must be >= 1, got {args.steps}, {args.repeats}")
    names = ["critic_163_inputs", "critic_42_inputs", "adam_default", "adam_foreach", "adam_fused"]
    runs: dict[str, list[float]] = {n: [] for n in names}
    for _ in range(args.repeats):
        runs["critic_163_inputs"].append(critic_step_ms(163, args.steps))
        runs["critic_42_inputs"].append(critic_step_ms(42, args.steps))
        for kind in ("default", "foreach", "fused"):
            runs[f"adam_{kind}"].append(adam_step_ms(kind, args.steps))
    ranges = {n: [round(min(v), 3), round(max(v), 3)] for n, v in runs.items()}
    for n, (lo, hi) in ranges.items():
        print(f"{n:20s} {lo:7.3f}-{hi:7.3f} ms per step")
    saved = [20 * (a - b) for a, b in zip(runs["critic_163_inputs"], runs["critic_42_inputs"], strict=True)]
    print(f"the height map's columns: {min(saved):.0f}-{max(saved):.0f} ms per update of 20 mini-batch steps")
    if args.out:
        write_results(args.out, vars(args), ms_per_step=ranges, height_map_ms_per_update=[min(saved), max(saved)])


if __name__ == "__main__":
    main()
