"""Does the policy raise its feet when it sees an obstacle? Swing apexes along a ``vmts sim2sim`` course.

Run:  python analysis/swing_apex.py RUN.json [RUN.json ...] [--labels A B ...] [--out F.png]

Reads the JSONs that ``vmts sim2sim`` writes (each swing's apex height over the ground under the foot,
with the foot's x at the apex) and draws, for each run, the apexes against x above the course's ground
profile, the obstacles shaded and the 0.6 m before each marked, and under it the depth strip (each
frame's centre column at the base's x then): the paper's figure of a student that sees a step and
lifts its feet before it. Prints each run's mean apex before the obstacles and away from them.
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


def load_strip(run_json: Path, run: dict) -> dict | None:
    """The run's depth strip (``vmts sim2sim`` writes it beside the JSON), or None for a blind policy."""
    name = run.get("depth_strip")
    if not name:
        return None
    with np.load(run_json.parent / name) as f:
        return {"base_x_m": f["base_x_m"].astype(float), "column_m": f["column_m"].astype(float)}


def draw_strip(ax, strip: dict, label: str) -> None:
    """The centre column of each depth frame the policy got, at the base's x then (top row up; 0 = no return)."""
    order = np.argsort(strip["base_x_m"], kind="stable")
    x, cols = strip["base_x_m"][order], strip["column_m"][order]  # [frames], [frames, rows]
    edges = np.concatenate([[x[0] - 0.01], 0.5 * (x[1:] + x[:-1]), [x[-1] + 0.01]])
    rows = np.arange(cols.shape[1] + 1)
    mesh = ax.pcolormesh(edges, rows, np.ma.masked_equal(cols.T, 0.0), cmap="viridis_r", shading="flat")
    ax.invert_yaxis()
    ax.set_ylabel("row")
    ax.set_title(f"{label}: depth at the image's centre column against the base's x (white: no return)", fontsize=9)
    cax = ax.inset_axes((1.005, 0.0, 0.012, 1.0))  # beside the panel: its width stays the apex panel's
    ax.figure.colorbar(mesh, cax=cax, label="m")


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

    strips = [load_strip(path, r) for path, r in zip(args.runs, runs, strict=True)]
    panels = [(i, "apex") for i in range(len(runs))]
    panels += [(i, "strip") for i, st in enumerate(strips) if st is not None and len(st["column_m"])]
    panels.sort()
    heights = [2.6 if kind == "apex" else 1.4 for _, kind in panels]
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(10, sum(heights)), squeeze=False, sharex=True, height_ratios=heights
    )
    for (i, kind), ax in zip(panels, axes[:, 0], strict=True):
        if kind == "strip":
            draw_strip(ax, strips[i], labels[i])
            continue
        run, label = runs[i], labels[i]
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
    fig.tight_layout()
    axes[-1, 0].set_xlabel("x along the course (m); orange: the 0.6 m before an obstacle")
    out = save_figure(fig, Path(args.out))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
