"""Student runs side by side: behaviour loss and episode length against wall time or iterations.

Run:  python analysis/distillation_curves.py --runs "1 pass=RUN_A" "2 passes=RUN_B" \
          [--minutes 5 10 20 30] [--window-min 2] [--out results/students/recipe/distillation_curves.png]
      python analysis/distillation_curves.py --runs ... --iterations 200 400 800 [--window-it 50] [--out F]

A distillation budget is wall time (the student recipe: 60 min on 2 cores), so two settings that
change the cost of an iteration are compared at the same minute, not the same iteration. Prints,
per run and minute, the mean behaviour loss (action MSE against the teacher), the mean episode
length (s) and the iteration reached, each over the ``window-min`` minutes up to that minute; and
draws both curves against wall time (means over the same window) when ``--out`` is given.

Runs made on machines of different speeds (the same 2-core budget has given 2.1 to 4.5 s an
iteration) compare at the same iteration instead: ``--iterations`` puts the points and the
curves' axis at iterations, each mean over the ``window-it`` iterations up to the point.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from vmts.evaluation.curves import read_metrics, save_figure
from vmts.measurements import machine_info
from vmts.outputs import atomic_write_text


def window_means(
    m: dict[str, list[float]], point: float, window: float, by_iteration: bool = False
) -> dict[str, float] | None:
    """Means of the behaviour loss and episode length over ``(point - window, point]`` (None: none logged).

    ``point`` and ``window`` are minutes of wall time, or iterations when ``by_iteration``.
    """
    xs = m["iteration"] if by_iteration else [w / 60 for w in m["wall_s"]]
    rows = [i for i, x in enumerate(xs) if point - window < x <= point]
    if not rows:
        return None
    return {
        "behavior_loss": statistics.fmean(m["loss/behavior"][i] for i in rows),
        "episode_length_s": statistics.fmean(m["mean_episode_length_s"][i] for i in rows),
        "iteration": m["iteration"][rows[-1]],
        "minute": m["wall_s"][rows[-1]] / 60,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="+", required=True, help="LABEL=RUN_FOLDER (each holds metrics.csv[.gz])")
    ap.add_argument("--minutes", type=float, nargs="+", default=[5, 10, 20, 30, 45, 60])
    ap.add_argument("--window-min", type=float, default=2.0, help="minutes averaged up to each minute")
    ap.add_argument("--iterations", type=float, nargs="+", default=None, help="compare at these iterations instead")
    ap.add_argument("--window-it", type=float, default=50.0, help="iterations averaged up to each iteration")
    ap.add_argument("--out", default="", help="PNG of the curves (and a JSON of the table beside it)")
    args = ap.parse_args()
    runs: dict[str, dict[str, list[float]]] = {}
    for item in args.runs:
        label, sep, path = item.partition("=")
        if not sep or not label or not path:
            raise SystemExit(f"--runs takes LABEL=RUN_FOLDER, got {item!r}")
        runs[label] = read_metrics(path)
    by_it = args.iterations is not None
    points, window = (args.iterations, args.window_it) if by_it else (args.minutes, args.window_min)
    if window <= 0:
        raise SystemExit(f"the window must be > 0, got {window!r}")
    print(f"window {window:g} {'iterations' if by_it else 'min'}; machine: {machine_info()}")
    print(f"{'run':<24} {'min':>6} {'iteration':>9} {'behaviour loss':>15} {'episode (s)':>12}")
    table: dict[str, list[dict]] = {}
    for label, m in runs.items():
        table[label] = []
        for point in points:
            w = window_means(m, point, window, by_it)
            if w is None:
                continue
            table[label].append({"point": point, **w})
            print(
                f"{label:<24} {w['minute']:>6.1f} {w['iteration']:>9.0f} {w['behavior_loss']:>15.3f} "
                f"{w['episode_length_s']:>12.2f}"
            )
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
        for label, m in runs.items():
            end = m["iteration"][-1] if by_it else m["wall_s"][-1] / 60
            step = window / 4
            grid = [window + k * step for k in range(int((end - window) / step) + 1)]
            pts = [(t, window_means(m, t, window, by_it)) for t in grid]
            pts = [(t, w) for t, w in pts if w is not None]
            axes[0].plot([t for t, _ in pts], [w["behavior_loss"] for _, w in pts], label=label)
            axes[1].plot([t for t, _ in pts], [w["episode_length_s"] for _, w in pts], label=label)
        for ax, title in zip(axes, ("behaviour loss (action MSE)", "mean episode length (s of 20)"), strict=True):
            ax.set_xlabel("iteration" if by_it else "wall time (min)")
            ax.set_title(title)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        out = save_figure(fig, Path(args.out))
        atomic_write_text(
            out.with_suffix(".json"),
            json.dumps(
                {
                    "axis": "iteration" if by_it else "minute",
                    "window": window,
                    "machine": machine_info(),
                    "runs": table,
                },
                indent=1,
            )
            + "\n",
        )
        print(f"wrote {out} and {Path(out).with_suffix('.json')}")


if __name__ == "__main__":
    main()
