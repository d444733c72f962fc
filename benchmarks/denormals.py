"""What subnormal floats cost the PPO update on a CPU: one mini-batch step with and without flushing them.

Run:  python benchmarks/denormals.py CKPT [CKPT ...] [--repeats 5] [--out results/training_loop/denormals.json]

For each checkpoint (of a teacher or Blind) it rebuilds the trainer (64 robots of the checkpoint's
env, which only supplies observations), loads the networks, walks the robots 30 policy steps and
draws a mini-batch of 6144 of their observations (one of the 20 mini-batches of a 1024-robot x
24-step iteration). It then times the actor's and critic's forward and backward passes on it, one
thread, alternating ``torch.set_flush_denormal(False)`` and ``(True)`` ``--repeats`` times, and
counts the subnormal values (0 < |x| < 1.18e-38) in the parameters' gradients. Late in a run the
networks' activations can hold many subnormal values, which x86 CPUs compute in microcode, tens of
times slower than normal ones (measured here: the gradients hold none).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from vmts.measurements import default_out, write_results
from vmts.training.checkpoint import load_checkpoint, train_cfg_of
from vmts.training.runner import Trainer

TINY = torch.finfo(torch.float32).tiny


def measure(checkpoint: str, repeats: int) -> dict:
    data = load_checkpoint(checkpoint)
    cfg = train_cfg_of(data)
    cfg.env.num_envs, cfg.env.nthread, cfg.max_iterations, cfg.torch_threads = 64, 1, 1, 1
    trainer = Trainer(cfg, run_dir=tempfile.mkdtemp(prefix="denormals_"))
    trainer.alg.load(data, {"actor": True, "critic": True}, strict=False)  # slim checkpoints: no optimizer
    actor, critic = trainer.alg.actor, trainer.alg.critic
    obs = trainer.env.get_observations()
    with torch.no_grad():
        for _ in range(30):
            obs, *_ = trainer.env.step(actor(obs))
    batch = obs[torch.randint(0, obs.batch_size[0], (6144,), generator=torch.Generator().manual_seed(0))].clone()

    def step() -> None:
        actor.zero_grad()
        critic.zero_grad()
        (actor(batch).square().sum() + critic(batch).square().sum()).backward()

    times: dict[str, list[float]] = {"kept": [], "flushed": []}
    for _ in range(repeats):
        for name, flush in (("kept", False), ("flushed", True)):
            torch.set_flush_denormal(flush)
            step()
            t0 = time.perf_counter()
            for _ in range(4):
                step()
            times[name].append((time.perf_counter() - t0) / 4 * 1000)
    torch.set_flush_denormal(False)
    step()
    grads = torch.cat([p.grad.flatten() for p in [*actor.parameters(), *critic.parameters()] if p.grad is not None])
    subnormal = float(((grads != 0) & (grads.abs() < TINY)).float().mean())
    trainer.close()
    return {"iteration": int(data["iter"]), "ms_per_minibatch": times, "subnormal_share_of_gradients": subnormal}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    torch.set_num_threads(1)
    results = {}
    for ckpt in args.checkpoints:
        r = results[ckpt] = measure(ckpt, args.repeats)
        kept, flushed = r["ms_per_minibatch"]["kept"], r["ms_per_minibatch"]["flushed"]
        ratios = [k / f for k, f in zip(kept, flushed, strict=True)]
        print(
            f"{ckpt} (iteration {r['iteration']}): one mini-batch fwd+bwd {min(kept):.1f}-{max(kept):.1f} ms with "
            f"subnormals, {min(flushed):.1f}-{max(flushed):.1f} ms flushed (x{min(ratios):.2f}-{max(ratios):.2f}); "
            f"{r['subnormal_share_of_gradients']:.2%} of the gradients are subnormal"
        )
    write_results(Path(args.out), vars(args), checkpoints=results)


if __name__ == "__main__":
    main()
