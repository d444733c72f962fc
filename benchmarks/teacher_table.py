"""Tables of the teacher comparison from the eval JSONs that ``vmts eval`` wrote.

Run:  python benchmarks/teacher_table.py [--root results/teachers] [--methods vmts_teacher ts_teacher blind]
                                         [--levels 0 3 6]

Expects ``<root>/<method>/eval_level<L>.json`` (``vmts eval --checkpoint ... --terrain-level L --output ...``)
and prints, per level, velocity error (m/s) / survival (s) per terrain type for every method and the
zero-action robot, plus the mean terrain level at the end of training from each run's metrics.csv.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vmts.evaluation.curves import read_metrics


def cell(m: dict) -> str:
    return f"{m['lin_vel_error_m_s']:.3f} / {m['survival_time_s']:.1f} s"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--root", default="results/teachers")
    ap.add_argument("--methods", nargs="+", default=["vmts_teacher", "ts_teacher", "blind"])
    ap.add_argument("--levels", nargs="+", type=int, default=[0, 3, 6])
    args = ap.parse_args()
    root = Path(args.root)
    print("| method | iterations | final terrain level | mean of last 50 its |")
    print("|---|---|---|---|")
    for m in args.methods:
        metrics = read_metrics(root / m)
        lv = [v for v in metrics["Curriculum/terrain_level"] if v == v]
        print(f"| {m} | {int(metrics['iteration'][-1])} | {lv[-1]:.2f} | {sum(lv[-50:]) / len(lv[-50:]):.2f} |")
    for level in args.levels:
        runs = {m: json.loads((root / m / f"eval_level{level}.json").read_text()) for m in args.methods}
        first = runs[args.methods[0]]
        types = list(first["policy"].get("per_terrain_type", {}))
        print(f"\nlevel {level}: lin. velocity error (m/s) / survival (s of {first['settings']['duration_s']:.0f})")
        print("| type | " + " | ".join(args.methods) + " | zero action |")
        print("|---" * (len(args.methods) + 2) + "|")
        for t in [*types, "all"]:
            cols = []
            for m in args.methods:
                p = runs[m]["policy"]
                cols.append(cell(p if t == "all" else p["per_terrain_type"][t]))
            z = first["zero_action"]
            cols.append(cell(z if t == "all" else z["per_terrain_type"][t]))
            print(f"| {t} | " + " | ".join(cols) + " |")
        heights = ", ".join(f"{m} {runs[m]['policy']['base_height_error_m']:.3f}" for m in args.methods)
        print(f"base height error (m): {heights}")


if __name__ == "__main__":
    main()
