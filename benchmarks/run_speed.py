"""Training speed over whole runs, from their metrics: where a short benchmark misses what changes late.

Run:  python benchmarks/run_speed.py RUN [RUN ...] [--windows 1-500 501-1000 ...] [--out F.json]

For each run folder (its ``metrics.csv`` or ``metrics.csv.gz``, as ``vmts train`` writes them): the
iterations, the wall time, the whole run's samples/s (iterations x samples per iteration / wall
time, the figure a user waits for) and, per window of iterations, the median samples/s and the
median collection and update times. Samples per iteration come from the run's ``config.json``
(robots x steps per env). A run's clock includes its checkpoints and logs; nothing is re-measured,
so the figures are only as quiet as the machine was when the runs trained.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from vmts.evaluation.curves import read_metrics
from vmts.measurements import default_out, write_results


def window(text: str) -> tuple[int, int]:
    lo, _, hi = text.partition("-")
    return int(lo), int(hi)


def run_speed(run: Path, windows: list[tuple[int, int]]) -> dict:
    m = read_metrics(run)
    cfg = json.loads((run / "config.json").read_text())
    per_it = cfg["env"]["num_envs"] * cfg["num_steps_per_env"]
    it, wall = m["iteration"], m["wall_s"]
    out: dict = {
        "run": str(run),
        "method": cfg["method"],
        "samples_per_iteration": per_it,
        "iterations": int(it[-1]),
        "wall_min": round(wall[-1] / 60, 1),
        "whole_run_samples_per_s": round(it[-1] * per_it / wall[-1]),
        "windows": {},
    }
    for lo, hi in windows:
        rows = [i for i, x in enumerate(it) if lo <= x <= hi]
        if not rows:
            continue
        out["windows"][f"{lo}-{hi}"] = {
            "iterations": len(rows),
            "median_samples_per_s": round(statistics.median(m["samples_per_s"][i] for i in rows)),
            "median_collect_s": round(statistics.median(m["collect_s"][i] for i in rows), 3),
            "median_learn_s": round(statistics.median(m["learn_s"][i] for i in rows), 3),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument(
        "--windows",
        nargs="+",
        type=window,
        default=[(2, 500), (501, 1000), (1001, 1500), (1501, 2000), (2001, 2500), (2501, 3000)],
    )
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    rows = [run_speed(r, args.windows) for r in args.runs]
    for r in rows:
        wins = " | ".join(
            f"{k}: {w['median_samples_per_s']} ({w['median_collect_s']} + {w['median_learn_s']} s)"
            for k, w in r["windows"].items()
        )
        head = f"{r['run']}: {r['iterations']} its in {r['wall_min']} min, {r['whole_run_samples_per_s']} samples/s"
        print(f"{head} | {wins}")
    write_results(args.out, {"runs": [str(r) for r in args.runs], "windows": args.windows}, runs=rows)


if __name__ == "__main__":
    main()
