"""Tables of a comparison from the eval JSONs that ``vmts eval`` wrote into each run's results folder.

Run:  python analysis/teacher_table.py [--runs results/teachers/vmts_teacher results/teachers/ts_teacher
                                          results/teachers/blind] [--levels 0 3 6]

Expects ``<run>/eval_level<L>.json`` (``vmts eval --checkpoint ... --terrain-level L --output ...``) in every
run folder and prints, per level, velocity error (m/s) / survival (s) per terrain type for every run and
the zero-action robot (from the first run whose JSON has it), the base height error, and the mean terrain
level at the end of each run's training from its metrics.csv.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vmts.evaluation.curves import read_metrics

TEACHERS = ("results/teachers/vmts_teacher", "results/teachers/ts_teacher", "results/teachers/blind")


def cell(m: dict) -> str:
    return f"{m['lin_vel_error_m_s']:.3f} / {m['survival_time_s']:.1f} s"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", nargs="+", default=list(TEACHERS))
    ap.add_argument("--levels", nargs="+", type=int, default=[0, 3, 6])
    args = ap.parse_args()
    runs = [Path(r) for r in args.runs]
    names = [r.name for r in runs]
    print("| run | iterations | final terrain level | mean of last 50 its |")
    print("|---|---|---|---|")
    for run in runs:
        metrics = read_metrics(run)
        lv = [v for v in metrics["Curriculum/terrain_level"] if v == v]
        print(f"| {run.name} | {int(metrics['iteration'][-1])} | {lv[-1]:.2f} | {sum(lv[-50:]) / len(lv[-50:]):.2f} |")
    for level in args.levels:
        evals = {r.name: json.loads((r / f"eval_level{level}.json").read_text()) for r in runs}
        zero = next((e["zero_action"] for e in evals.values() if "zero_action" in e), None)
        first = evals[names[0]]
        types = list(first["policy"].get("per_terrain_type", {}))
        print(f"\nlevel {level}: lin. velocity error (m/s) / survival (s of {first['settings']['duration_s']:.0f})")
        print("| type | " + " | ".join(names) + (" | zero action |" if zero else " |"))
        print("|---" * (len(names) + 1 + bool(zero)) + "|")
        for t in [*types, "all"]:
            policies = [evals[n]["policy"] for n in names]
            cols = [cell(p if t == "all" else p["per_terrain_type"][t]) for p in policies]
            if zero:
                cols.append(cell(zero if t == "all" else zero["per_terrain_type"][t]))
            print(f"| {t} | " + " | ".join(cols) + " |")
        heights = ", ".join(f"{n} {evals[n]['policy']['base_height_error_m']:.3f}" for n in names)
        print(f"base height error (m): {heights}")


if __name__ == "__main__":
    main()
