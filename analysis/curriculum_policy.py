"""How often does the curriculum promote a *trained* policy? Its episodes, read by the real rule.

Run:  python analysis/curriculum_policy.py CHECKPOINT [--robots 512] [--level 0] [--seeds 2]
          [--out results/teachers/curriculum_policy.json]

``analysis/curriculum_rule.py`` measures ideal trackers; this one runs a checkpoint's deterministic
actor in its own training env (curriculum terrain, randomized physics and pushes, the training
command sampler), every robot placed on ``--level`` of its column, for one episode. At each robot's
first reset it records what the curriculum rule reads (:func:`vmts.terrain.curriculum.update_levels`):
whether the episode was lived to its end, the distance from the spawn, the progress credited along
the commands and the distance the commands asked for. Printed per terrain type (range over seeds):
the share lived, the credited share of the asked distance (median), and the share the rule would
promote at tracking shares 0.5 / 0.6 / 0.75 (past today's default promotion distance, or ``--promote-distance-m``).
This is the figure that sets ``TerrainCfg.promote_tracking``: a share a competent policy reaches.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.policy import load_policy, load_train_cfg
from vmts.measurements import machine_info
from vmts.outputs import atomic_write_text
from vmts.terrain.config import TERRAIN_TYPES, TerrainCfg

SHARES = (0.5, 0.6, 0.75)
"""Tracking shares at which promotion is counted."""


def episodes(checkpoint: str, robots: int, level: int, seed: int) -> dict[str, torch.Tensor]:
    """Each robot's first episode from ``level``: [robots] type, lived, distance, progress, asked."""
    train_cfg, data = load_train_cfg(checkpoint)
    cfg = train_cfg.env
    cfg.num_envs, cfg.seed = robots, seed
    if cfg.terrain.kind != "curriculum":
        raise SystemExit(f"{checkpoint} was trained on {cfg.terrain.kind!r} ground; expected a curriculum checkpoint")
    env = LocomotionEnv(cfg, device="cpu")
    policy = load_policy(data, train_cfg, env)
    env.place_on_level(level)
    types = env.terrain.terrain_type().clone()
    rec = {k: torch.full((robots,), float("nan")) for k in ("lived", "distance", "progress", "asked")}
    seen = torch.zeros(robots, dtype=torch.bool)
    reset = env.terrain.reset

    def record(ids: torch.Tensor, distance, progress, asked, survived) -> None:
        first = ~seen[ids]
        for key, value in zip(rec, (survived.float(), distance, progress, asked), strict=True):
            rec[key][ids[first]] = value[first].float()
        seen[ids] = True
        reset(ids, distance, progress, asked, survived)

    env.terrain.reset = record  # the benchmark reads the rule's inputs; the env is not changed
    obs = env.get_observations()
    for _ in range(int(env.max_episode_length) + 1):
        obs, _, dones, _ = env.step(policy(obs))
        policy.reset(dones)
        if bool(seen.all()):
            break
    return {"type": types} | rec


def summarize(ep: dict[str, torch.Tensor], promote_m: float) -> dict[str, dict[str, float]]:
    """Per type (and ``all``): lived share, median credited share, promoted share at each of SHARES."""
    out = {}
    for t, name in [(-1, "all"), *enumerate(TERRAIN_TYPES)]:
        m = torch.ones_like(ep["lived"], dtype=torch.bool) if t < 0 else ep["type"] == t
        if not bool(m.any()):
            continue
        lived = ep["lived"][m] > 0.5
        share = ep["progress"][m] / ep["asked"][m].clamp(min=1e-6)
        far = (ep["distance"][m] > promote_m) & (ep["progress"][m] > promote_m) & lived
        row = {"robots": int(m.sum()), "lived": float(lived.float().mean()), "median_share": float(share.median())}
        row["median_share_lived"] = float(share[lived].median()) if bool(lived.any()) else float("nan")
        for s in SHARES:
            row[f"promoted_{s}"] = float((far & (share >= s)).float().mean())
        out[name] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("checkpoint")
    ap.add_argument("--robots", type=int, default=512)
    ap.add_argument("--level", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--promote-distance-m", type=float, default=None, help="default: today's TerrainCfg default")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    promote_m = TerrainCfg().promote_threshold_m if args.promote_distance_m is None else args.promote_distance_m
    runs = [
        summarize(episodes(args.checkpoint, args.robots, args.level, 9300 + s), promote_m) for s in range(args.seeds)
    ]
    print(
        f"{args.checkpoint}: {args.robots} robots on level {args.level}, one training episode each, "
        f"{args.seeds} seeds; promotion past {promote_m} m; range over seeds"
    )
    cols = ["lived", "median_share_lived", *(f"promoted_{s}" for s in SHARES)]
    print(f"{'type':<12} " + " ".join(f"{c:>20}" for c in cols))
    for name in runs[0]:
        cells = []
        for c in cols:
            vals = [r[name][c] for r in runs]
            cells.append(f"{min(vals):9.2f}-{max(vals):<9.2f}" + " ")
        print(f"{name:<12} " + " ".join(f"{c:>20}" for c in cells))
    wall = time.perf_counter() - t0
    print(f"{wall:.0f} s on {machine_info()}")
    if args.out:
        out = {"checkpoint": args.checkpoint, "robots": args.robots, "level": args.level, "seeds": args.seeds}
        out |= {"promote_distance_m": promote_m, "runs": runs, "wall_s": wall, "machine": machine_info()}
        atomic_write_text(args.out, json.dumps(out, indent=2))
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
