"""How often can the terrain curriculum promote a robot? Ideal trackers under the real sampler and rule.

Run:  python analysis/curriculum_rule.py [--robots 4000] [--seeds 3] [--out results/teachers/curriculum_rule.json]

A robot that tracks every command of the env's sampler exactly (no physics: see
:func:`vmts.envs.commands.ideal_tracker_episodes`) walks 20 s episodes from the tile centre; the
curriculum rule (:func:`vmts.terrain.curriculum.update_levels`) then promotes, keeps or demotes it.
The fraction promoted is the most a policy can climb per episode: a policy promoted in a fraction p
of its episodes needs about 1 / p episodes per level, and a 2-core training of 1000 iterations x
24 steps gives each robot at most 24 episodes of 20 s. Printed per rule variant, for a perfect
tracker and one that walks at 80% of every command (about the velocity error of a 1000-iteration
teacher), as the range over seeds: the share promoted, the share promoted among the episodes whose
commands carry a perfect tracker out of the tile's easy centre (2 m from the spawn, "of out"), and
the share demoted.

- ``default``: this project's rule (promote past 2 m, credited >= half the commanded distance);
- ``legged_gym``: promote past half an 8 m tile, no tracking share (the rule before this one);
- ``promote_3m``: the default rule with ``--env.terrain.promote-distance-m 3``;
- ``one_command``: the default rule, one command per episode (``--env.commands.resampling-time-s 20``);
- ``resample_5s``: the default rule, commands re-drawn every 5 s (LimX's pointfoot setup).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import torch

from vmts.envs.commands import ideal_tracker_episodes
from vmts.envs.config import CommandsCfg
from vmts.measurements import machine_info
from vmts.outputs import atomic_write_text
from vmts.terrain import TerrainCfg
from vmts.terrain.curriculum import update_levels

START_LEVEL = 4
"""Level every robot starts its episode on (any level below the top behaves alike)."""

VARIANTS: dict[str, tuple[CommandsCfg, TerrainCfg]] = {
    "default": (CommandsCfg(), TerrainCfg()),
    "legged_gym": (CommandsCfg(), TerrainCfg(promote_distance_m=4.0, promote_tracking=0.0)),
    "promote_3m": (CommandsCfg(), TerrainCfg(promote_distance_m=3.0)),
    "one_command": (replace(CommandsCfg(), resampling_time_s=20.0), TerrainCfg()),
    "resample_5s": (replace(CommandsCfg(), resampling_time_s=5.0), TerrainCfg()),
}


def rates(cfg: CommandsCfg, terrain: TerrainCfg, robots: int, seed: int, speed: float) -> tuple[float, float, float]:
    """(promoted, promoted of the episodes carried out, demoted) of ``robots`` episodes at ``speed`` x the commands.

    "Carried out": a perfect tracker of the same commands (same seed) ends out of the tile's easy centre,
    farther than twice the flat platform's half-width (2 m) from its spawn.
    """
    far = terrain.promote_threshold_m
    centre = 2.0 * terrain.platform_half_m
    distance, progress, asked = ideal_tracker_episodes(
        cfg, robots, torch.Generator().manual_seed(seed), speed_factor=speed
    )
    perfect = distance if speed == 1.0 else ideal_tracker_episodes(cfg, robots, torch.Generator().manual_seed(seed))[0]
    levels = torch.full((robots,), START_LEVEL)
    lived = torch.ones(robots, dtype=torch.bool)
    new = update_levels(levels, distance, progress, asked, lived, terrain.num_levels, far, terrain.promote_tracking)
    up, out = new > START_LEVEL, perfect > centre
    return float(up.float().mean()), float(up[out].float().mean()), float((new < START_LEVEL).float().mean())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", type=int, default=4000)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)  # light: leave the other core to whatever trains beside it
    t0 = time.perf_counter()
    results: dict[str, dict] = {}
    tile_m = TerrainCfg().tile_size_m
    print(f"{args.robots} robots x {args.seeds} seeds, 20 s episodes, {tile_m} m tiles; range over seeds")
    print(f"{'variant':<12} {'speed':>5}  {'promoted':>13}  {'of out':>13}  {'demoted':>13}  episodes/level")
    for name, (cfg, terrain) in VARIANTS.items():
        results[name] = {
            "resampling_time_s": cfg.resampling_time_s,
            "promote_distance_m": terrain.promote_threshold_m,
            "promote_tracking": terrain.promote_tracking,
        }
        for speed in (1.0, 0.8):
            rows = [rates(cfg, terrain, args.robots, seed, speed) for seed in range(args.seeds)]
            up, out, down = ([r[i] for r in rows] for i in range(3))
            results[name][f"speed_{speed}"] = {"promoted": up, "promoted_of_out": out, "demoted": down}
            per_level = f"{1 / max(up):.1f}-{1 / min(up):.1f}" if min(up) > 0 else "never"
            print(
                f"{name:<12} {speed:>5.1f}  {min(up):5.1%}-{max(up):5.1%}  {min(out):5.1%}-{max(out):5.1%}"
                f"  {min(down):5.1%}-{max(down):5.1%}  {per_level}"
            )
    wall = time.perf_counter() - t0
    print(f"{wall:.1f} s on {machine_info()}")
    if args.out:
        out = {"robots": args.robots, "seeds": args.seeds, "tile_m": tile_m, "variants": results}
        atomic_write_text(args.out, json.dumps(out | {"wall_s": wall, "machine": machine_info()}, indent=2))
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
