"""Does the policy raise its feet when it sees an obstacle? Swing apexes along a ``vmts sim2sim`` course.

Run:  python analysis/swing_apex.py RUN.json [RUN.json ...] [--labels A B ...] [--out F.png]

Reads the JSONs that ``vmts sim2sim`` writes (each swing's apex height over the ground under the foot,
with the foot's x at the apex) and draws, for each run, the apexes against x above the course's ground
profile, the obstacles shaded and the 0.6 m before each marked: the paper's figure of a student that
lifts its feet before a step. Prints each run's mean apex before the obstacles and away from them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from vmts.deploy.courses import load_course
from vmts.deploy.sim2sim import APPROACH_M
from vmts.evaluation.curves import save_figure
from vmts.measurements import default_out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="sim2sim JSONs (one course each)")
    ap.add_argument("--labels", nargs="*", default=None)
    ap.add_argument("--out", default=default_out(__file__).replace(".json", ".png"))
    args = ap.parse_args()
    labels = args.labels or [p.stem for p in args.runs]
    if len(labels) != len(args.runs):
        ap.error(f"--labels: {len(labels)} labels for {len(args.runs)} runs")
    runs = [json.loads(p.read_text()) for p in args.runs]
    missing = [str(p) for p, r in zip(args.runs, runs, strict=True) if "swing_apexes" not in r]
    if missing:
        ap.error(f"{missing}: no swing_apexes (written by vmts sim2sim since it records each swing)")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(runs), 1, figsize=(10, 2.6 * len(runs)), squeeze=False, sharex=True)
    for ax, run, label in zip(axes[:, 0], runs, labels, strict=True):
        course = load_course(run["course"])
        apexes = np.array(run["swing_apexes"], dtype=float).reshape(-1, 2)
        x = np.linspace(-1.0, max([run["distance_m"], *(ob["end_m"] for ob in run["obstacles"])]) + 1.0, 400)
        ground = course.ground_height(x)
        ax.plot(x, 100 * (ground - ground.min()), color="0.5", lw=1, label="ground (cm above its lowest)")
        for ob in run["obstacles"]:
            ax.axvspan(ob["start_m"] - APPROACH_M, ob["start_m"], color="tab:orange", alpha=0.15, lw=0)
            ax.axvspan(ob["start_m"], max(ob["end_m"], ob["start_m"] + 0.02), color="0.7", alpha=0.4, lw=0)
        ax.scatter(apexes[:, 0], 100 * apexes[:, 1], s=12, color="tab:blue", label="swing apex over the ground")
        before, away = run.get("foot_clearance_before_obstacles_m"), run.get("foot_clearance_away_m")
        fell = f", fell at {run['time_s']:.1f} s ({run['fall_cause']})" if run["fell"] else ""
        ax.set_title(
            f"{label}: {run['course']}, {run['actuator']}; apex before obstacles "
            f"{100 * before if before else float('nan'):.1f} cm, away {100 * away if away else float('nan'):.1f} cm"
            f"{fell}",
            fontsize=9,
        )
        ax.set_ylabel("height (cm)")
        ax.grid(alpha=0.3)
        print(
            f"{label}: before obstacles {before} m ({run['swings_before_obstacles']} swings), away {away} m "
            f"({run['swings_away']} swings), crossed {run['crossed']}/{len(run['obstacles'])}{fell}"
        )
    axes[0, 0].legend(fontsize=7, loc="upper left")
    axes[-1, 0].set_xlabel("x along the course (m); orange: the 0.6 m before an obstacle")
    out = save_figure(fig, Path(args.out))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
