"""Does a policy walk out onto hard terrain, or survive by staying on its spawn platform?

Run:  python analysis/walk_out.py --policies NAME=CKPT [NAME=CKPT ...] [--levels 1 3 5 7 9]
          [--num-envs 140] [--seeds 1] [--out DIR]

For each checkpoint and level it runs ``vmts eval``'s tile protocol (every robot on that row of
training's tile grid, 20 s, nominal physics: ``--terrain-level L --no-randomize-physics``, no
zero-action reference) and prints, per terrain type, the share of robots that walked out past the
curriculum's promotion distance alive (``walked_out_fraction``) and their survival time. A robot
spawns on the flat centre of its tile; on ``stairs_up`` the steps rise from there, on
``slope_down`` the ground falls away. Survival alone reads a robot that steps in place on the
platform as one that crossed the stairs; the walked-out share tells the two apart. Each level's
column names what it is (step height, slope angle, from the checkpoint's terrain settings).
Writes ``DIR/<name>_level<L>.json`` (the eval JSONs, seeds averaged) and ``DIR/walk_out.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from vmts.evaluation.evaluate import EvalCfg, evaluate
from vmts.evaluation.policy import load_train_cfg
from vmts.measurements import machine_info
from vmts.outputs import atomic_write_text
from vmts.terrain.config import TerrainCfg
from vmts.terrain.tile_types import SlopeCfg, StairsCfg


def level_label(terrain: TerrainCfg, kind: str, level: int) -> str:
    """What row ``level`` of tile type ``kind`` asks of a robot, in the field's units ('' for other types)."""
    d, s = terrain.difficulty(level), terrain.types.of(kind)
    if isinstance(s, StairsCfg):
        return f"{100 * (s.step_min_m + (s.step_max_m - s.step_min_m) * d):.0f} cm"
    if isinstance(s, SlopeCfg):
        return f"{math.degrees(math.atan(s.max_slope * d)):.0f} deg"
    return ""


def table(runs: dict[str, dict[int, dict]], terrain: TerrainCfg) -> str:
    """Markdown: a row per (policy, terrain type), a column per level; cells 'walked out % / survival s'."""
    levels = sorted({lv for by_level in runs.values() for lv in by_level})
    first = next(iter(next(iter(runs.values())).values()))
    kinds = list(first["policy"]["per_terrain_type"])
    head = ["policy", "terrain"] + [f"level {lv}" for lv in levels]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, by_level in runs.items():
        for kind in kinds:
            cells = []
            for lv in levels:
                row = by_level[lv]["policy"]["per_terrain_type"].get(kind)
                what = level_label(terrain, kind, lv)
                cells.append(
                    "-"
                    if row is None
                    else f"{100 * row['walked_out_fraction']:.0f}% / {row['survival_time_s']:.1f} s"
                    + (f" ({what})" if what else "")
                )
            lines.append(f"| {name} | {kind} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policies", nargs="+", required=True, help="NAME=path/to/model_N.pt")
    ap.add_argument("--levels", nargs="+", type=int, default=[1, 3, 5, 7, 9])
    ap.add_argument("--num-envs", type=int, default=140, help="robots per run, by the checkpoint's type shares")
    ap.add_argument("--seeds", type=int, default=1, help="seeds run one after the other, averaged")
    ap.add_argument("--out", type=Path, default=Path("logs/walk_out"))
    args = ap.parse_args()
    policies = {}
    for item in args.policies:
        name, sep, path = item.partition("=")
        if not sep or not name or not Path(path).is_file():
            raise SystemExit(f"--policies entries must be NAME=EXISTING_CHECKPOINT.pt, got {item!r}")
        policies[name] = path
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    runs: dict[str, dict[int, dict]] = {}
    terrain = None
    for name, ckpt in policies.items():
        train_cfg, _ = load_train_cfg(ckpt)
        terrain = terrain or train_cfg.env.terrain
        runs[name] = {}
        slug = name.lower().replace(" ", "_").replace("/", "_")
        for lv in args.levels:
            cfg = EvalCfg(
                checkpoint=ckpt,
                protocol="tile",
                num_envs=args.num_envs,
                num_seeds=args.seeds,
                randomize_physics=False,
                zero_action_baseline=False,
                terrain_level=lv,
            )
            result = evaluate(cfg)
            atomic_write_text(args.out / f"{slug}_level{lv}.json", json.dumps(result, indent=1))
            runs[name][lv] = result
            print(f"{name} level {lv}: walked out {100 * result['policy']['walked_out_fraction']:.0f}%", flush=True)
    assert terrain is not None
    text = table(runs, terrain)
    settings = (
        f"\n{args.num_envs} robots per run, {args.seeds} seed(s), levels {args.levels}, nominal physics; "
        f"{time.perf_counter() - start:.0f} s on {machine_info()}\n"
    )
    atomic_write_text(args.out / "walk_out.md", text + settings)
    print(text + settings)


if __name__ == "__main__":
    main()
