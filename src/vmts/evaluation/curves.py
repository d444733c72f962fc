"""``vmts plot``: learning curves of a run from its ``metrics.csv``."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path


@dataclass
class PlotCfg:
    """``vmts plot``: draw a run's learning curves."""

    run: str
    """Run folder (holds metrics.csv) written by ``vmts train``."""
    output: str = ""
    """PNG path; default <run>/learning_curve.png."""


def read_metrics(run: str | Path) -> dict[str, list[float]]:
    """Columns of a run's metrics.csv as float lists (missing values are NaN)."""
    path = Path(run) / "metrics.csv"
    if not path.is_file():
        raise ValueError(f"no metrics.csv in run folder {str(run)!r}")
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{str(path)!r} has no rows yet")
    keys = list(rows[0])
    return {k: [float(r[k]) if r.get(k) not in (None, "") else math.nan for r in rows] for k in keys}


def plot_curves(cfg: PlotCfg) -> Path:
    """Mean reward, episode length and (on terrain) terrain level against iteration and wall time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = read_metrics(cfg.run)
    panels = [("mean_reward", "mean episode return"), ("mean_episode_length_s", "mean episode length (s)")]
    level_keys = [k for k in m if k.startswith("Curriculum/terrain_level")]
    if level_keys:
        panels.append(("Curriculum/terrain_level", "terrain level (mean)"))
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.6))
    minutes = [w / 60 for w in m["wall_s"]]
    for ax, (key, label) in zip(axes, panels, strict=True):
        if key == "Curriculum/terrain_level":
            for k in level_keys:
                name = k.split("/")[-1] if k.count("/") == 2 else "all"
                ax.plot(minutes, m[k], lw=2.5 if name == "all" else 1, label=name)
            ax.legend(fontsize=7)
        else:
            ax.plot(minutes, m[key])
        ax.set_xlabel("wall time (min)")
        ax.set_title(label)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{Path(cfg.run).name}: {int(m['iteration'][-1])} iterations", fontsize=10)
    fig.tight_layout()
    out = Path(cfg.output) if cfg.output else Path(cfg.run) / "learning_curve.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    print(f"wrote {out}")
    return out
