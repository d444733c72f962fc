"""Can the routing terms route the VMTS teacher's gate? The gate alone, on real observations.

Run:  python analysis/gate_landscape.py [--steps 2000] [--seeds 0 1 2]
          [--out results/teachers/routing/gate_landscape.json]

It collects observations of the CPU-terrain preset's robots on the curriculum (1024 robots, 48 steps
at the default joint targets: real height maps, states and terrain categories in the curriculum's
shares), builds the VMTS teacher of ``vmts train --preset cpu_terrain --method vmts_teacher``, and
trains *only its gate* (g, attention, logits, category prior) with Adam (lr 1e-3, PPO's) on
mini-batches of 6144 samples, with nothing but the routing terms as loss. This isolates what the
terms can do from PPO's own pull on the gate; it is not a training of the policy.

Variants (``VARIANTS``): the mutual-information term with load balancing, as main had them; the same
with a per-sample entropy penalty (a common way to sharpen gates); the same with the category prior
(``TeacherCfg.category_prior_std``). For each it prints and saves, every 250 steps, I(T; E) over the
paper's 4 categories, every expert's load, the mean per-sample entropy and each category's dominant
expert.
"""

from __future__ import annotations

import argparse
import json

import torch

from vmts.envs.locomotion import LocomotionEnv
from vmts.measurements import write_results
from vmts.policies.experts import batch_routing_information, gate_entropy, load_balance_loss
from vmts.terrain.categories import CATEGORY_MAPS
from vmts.training.config import preset
from vmts.training.methods import apply_method
from vmts.training.runner import build_algorithm_for

VARIANTS: dict[str, dict[str, float]] = {
    "mi+balance": {"routing": 0.05, "balance": 0.5, "entropy": 0.0, "prior_std": 0.0},
    "mi+balance+entropy": {"routing": 0.05, "balance": 0.5, "entropy": 0.01, "prior_std": 0.0},
    "mi+balance+prior": {"routing": 0.05, "balance": 0.5, "entropy": 0.0, "prior_std": 1.0},
}
"""Loss weights of each variant: routing (-I), balance (load balance), entropy (mean per-sample
entropy), and the category prior's initial spread."""

CATEGORIES = ("plane", "slope", "rough", "stairs")


def collect(num_envs: int, steps: int) -> tuple[dict, torch.Tensor]:
    """Observation batches of ``steps`` steps of ``num_envs`` robots, and [steps * num_envs] paper categories."""
    cfg = preset("cpu_terrain")
    cfg.method = "vmts_teacher"
    cfg = apply_method(cfg)
    cfg.env.num_envs = num_envs
    env = LocomotionEnv(cfg.env)
    table = torch.tensor(CATEGORY_MAPS["paper"])
    frames, categories = [], []
    try:
        obs = env.get_observations()
        zeros = torch.zeros(num_envs, env.num_actions)
        for _ in range(steps):
            frames.append(obs.clone())
            categories.append(table[env.terrain.terrain_type()])
            obs, *_ = env.step(zeros)
    finally:
        env.close()
    return {"env": env, "cfg": cfg, "frames": torch.cat(frames)}, torch.cat(categories)


def train_gate(data: dict, category: torch.Tensor, weights: dict[str, float], steps: int, seed: int) -> list[dict]:
    """Train one fresh teacher's gate under ``weights``; the routing measured every 250 steps."""
    cfg = data["cfg"]
    cfg.teacher.category_prior_std = weights["prior_std"]
    torch.manual_seed(seed)
    actor = build_algorithm_for(data["env"], cfg).actor
    frames = data["frames"]
    raw = torch.cat([frames[g] for g in actor.obs_groups], dim=-1)
    actor.obs_normalizer.train()
    actor.obs_normalizer.update(raw)  # this data's statistics, as PPO's first rollouts give them
    x = actor.obs_normalizer(raw).detach()
    onehot = torch.nn.functional.one_hot(category, len(CATEGORIES)).float()
    moe = actor.encoder.moe
    params = [p for n, p in moe.named_parameters() if not n.startswith("experts")]
    opt = torch.optim.Adam(params, lr=1e-3)
    g = torch.Generator().manual_seed(seed)

    def gate(rows: torch.Tensor) -> torch.Tensor:
        xs = x[rows]
        return moe.gate(actor.encoder.state(xs), actor.encoder.category(xs), actor.encoder.category(raw[rows]))

    curve = []
    for step in range(steps + 1):
        if step % 250 == 0:
            with torch.no_grad():
                a = gate(torch.arange(x.shape[0]))
                per_category = (onehot.T @ a) / onehot.sum(dim=0)[:, None]
                curve.append(
                    {
                        "step": step,
                        "mutual_information": round(float(batch_routing_information(a, onehot)), 4),
                        "load": [round(v, 3) for v in a.mean(dim=0).tolist()],
                        "sample_entropy": round(float(gate_entropy(a).mean()), 4),
                        "dominant": dict(zip(CATEGORIES, per_category.argmax(dim=1).tolist(), strict=True)),
                    }
                )
        if step == steps:
            break
        rows = torch.randint(0, x.shape[0], (6144,), generator=g)
        a = gate(rows)
        loss = weights["balance"] * load_balance_loss(a)
        loss = loss - weights["routing"] * batch_routing_information(a, onehot[rows])
        if weights["entropy"] > 0:
            loss = loss + weights["entropy"] * gate_entropy(a).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return curve


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--out", default="logs/analysis/gate_landscape.json")
    args = ap.parse_args()
    if args.steps < 1:
        raise SystemExit(f"--steps must be >= 1, got {args.steps}")
    data, category = collect(1024, 48)
    shares = torch.bincount(category, minlength=len(CATEGORIES)).float() / len(category)
    print("category shares", dict(zip(CATEGORIES, [round(v, 3) for v in shares.tolist()], strict=True)), flush=True)
    rows = []
    for name, weights in VARIANTS.items():
        for seed in args.seeds:
            curve = train_gate(data, category, weights, args.steps, seed)
            rows.append({"variant": name, "seed": seed, "final": curve[-1], "curve": curve})
            print(json.dumps({"variant": name, "seed": seed, **curve[-1]}), flush=True)
    settings = {"steps": args.steps, "seeds": args.seeds, "robots": 1024, "frames": 48, "batch": 6144, "lr": 1e-3}
    write_results(args.out, settings, variants=VARIANTS, category_shares=shares.tolist(), runs=rows)


if __name__ == "__main__":
    main()
