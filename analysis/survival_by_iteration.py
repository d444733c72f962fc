"""Does more training move a policy's level-L survival? One run's checkpoints, evaluated alike.

Run:  python analysis/survival_by_iteration.py --checkpoints RUN/model_700.pt RUN/model_1400.pt ...
          [--level 6] [--envs 140] [--seeds 3] [--out results/.../survival_by_iteration.json]

Evaluates every checkpoint with the tile protocol (``vmts eval --terrain-level L --num-seeds S``, the
same seeds for all) and prints, per checkpoint, the mean survival time and linear-velocity error
over the seeds with their 95% half-widths, beside the run's mean terrain level over the 50
iterations before the checkpoint (from its metrics.csv): where the curriculum had trained it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vmts.evaluation.curves import read_metrics
from vmts.evaluation.evaluate import EvalCfg, evaluate
from vmts.measurements import machine_info
from vmts.outputs import atomic_write_text


def train_level(run: Path, iteration: int, window: int = 50) -> float | None:
    """Mean ``Curriculum/terrain_level`` of the ``window`` iterations up to ``iteration`` (None without a log)."""
    try:
        m = read_metrics(run)
    except ValueError:  # no metrics.csv beside the checkpoint
        return None
    pairs = [
        (i, v)
        for i, v in zip(m["iteration"], m.get("Curriculum/terrain_level", []), strict=False)
        if iteration - window < i <= iteration
    ]
    return sum(v for _, v in pairs) / len(pairs) if pairs else None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoints", nargs="+", required=True)
    ap.add_argument("--level", type=int, default=6)
    ap.add_argument("--envs", type=int, default=140)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    settings = {"level": args.level, "envs": args.envs, "seeds": args.seeds, "seconds": args.seconds}
    rows = []
    for ckpt in args.checkpoints:
        cfg = EvalCfg(
            checkpoint=ckpt,
            num_envs=args.envs,
            duration_s=args.seconds,
            num_seeds=args.seeds,
            terrain_level=args.level,
            zero_action_baseline=False,
        )
        r = evaluate(cfg)
        one = args.seeds == 1
        ci = {} if one else r["policy_ci95"]
        row = {
            "checkpoint": ckpt,
            "iteration": r["iteration"],
            "train_terrain_level_last_50": train_level(Path(ckpt).parent, r["iteration"]),
            "survival_time_s": r["policy"]["survival_time_s"],
            "survival_time_s_ci95": ci.get("survival_time_s", 0.0),
            "lin_vel_error_m_s": r["policy"]["lin_vel_error_m_s"],
            "lin_vel_error_m_s_ci95": ci.get("lin_vel_error_m_s", 0.0),
            "on_platform_fraction": r["policy"].get("on_platform_fraction"),
            "per_seed_survival_s": [s["survival_time_s"] for s in r.get("policy_per_seed", [r["policy"]])],
        }
        rows.append(row)
        lvl = row["train_terrain_level_last_50"]
        print(
            f"it {row['iteration']:5d} | train level {'-' if lvl is None else f'{lvl:.2f}'} | level-{args.level} "
            f"survival {row['survival_time_s']:.1f} +- {row['survival_time_s_ci95']:.1f} s of {args.seconds:g} | "
            f"vel err {row['lin_vel_error_m_s']:.3f} +- {row['lin_vel_error_m_s_ci95']:.3f} m/s | "
            f"on platform {row['on_platform_fraction']:.2f}",
            flush=True,
        )
    out = {"rows": rows, "settings": settings, "machine": machine_info()}
    print(json.dumps(settings), json.dumps(out["machine"]))
    if args.out:
        atomic_write_text(Path(args.out), json.dumps(out, indent=2) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
