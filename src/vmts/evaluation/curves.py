"""``vmts plot``: learning curves of runs from their ``metrics.csv``, and a mixture-of-experts gate figure.

One run: return, episode length and terrain level (per type) against wall time, written to
``<run>/learning_curve.png``; a run whose actor is the VMTS teacher also gets ``<run>/gates.png``:
the gate's mean weight of each expert per terrain type (late in training) and the gate entropy
against iterations. Several runs (``--run A B C``): their terrain-level and episode-length curves
side by side in one figure, against iterations and against wall time.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from vmts.errors import ConfigError
from vmts.outputs import atomic_write, check_output
from vmts.terrain.config import TERRAIN_TYPES
from vmts.training.metrics_csv import metrics_file, open_metrics


@dataclass
class PlotCfg:
    """``vmts plot``: draw learning curves of one run, or compare several."""

    run: tuple[str, ...]
    """Run folder(s) (each holds metrics.csv) written by ``vmts train``; several = a comparison."""
    output: str = ""
    """PNG path; default <run>/learning_curve.png (and <run>/gates.png for an MoE run; with --output, the
    gate figure is <output stem>_gates.png beside it), or comparison.png beside the first run."""
    labels: tuple[str, ...] = ()
    """Legend labels of the runs of a comparison (default: folder names)."""
    gate_window: float = 0.1
    """Fraction of the last iterations over which the gate figure averages the weights."""


def read_metrics(run: str | Path) -> dict[str, list[float]]:
    """Columns of a run's metrics.csv (or metrics.csv.gz) as float lists (missing values are NaN).

    Raises:
        ConfigError: no metrics.csv, no rows, or a cell that is not a number (file, row and column named).
    """
    path = metrics_file(run)
    if path is None:
        raise ConfigError(f"no metrics.csv (nor metrics.csv.gz) in run folder {str(run)!r}")
    with open_metrics(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ConfigError(f"{str(path)!r} has no rows yet")
    keys = list(rows[0])
    out: dict[str, list[float]] = {k: [] for k in keys}
    for i, r in enumerate(rows, start=2):
        for k in keys:
            cell = r.get(k)
            try:
                out[k].append(float(cell) if cell not in (None, "") else math.nan)
            except ValueError as exc:
                raise ConfigError(f"{str(path)!r} line {i}, column {k!r}: {cell!r} is not a number") from exc
    return out


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, out: Path) -> Path:  # a matplotlib Figure
    """Lay ``fig`` out, write it to ``out`` as a 90 dpi PNG (atomically) and close it."""
    fig.tight_layout()
    atomic_write(out, lambda p: fig.savefig(p, dpi=90))
    _plt().close(fig)
    return out


def plot_curves(cfg: PlotCfg) -> Path:
    """Draw the figure(s) the config asks for; returns the main PNG."""
    runs = (cfg.run,) if isinstance(cfg.run, str) else tuple(cfg.run)
    if not runs:
        raise ConfigError("plot needs at least one --run folder")
    if cfg.labels and len(cfg.labels) != len(runs):
        raise ConfigError(f"--labels gives {len(cfg.labels)} labels for {len(runs)} runs")
    if not 0 < cfg.gate_window <= 1:
        raise ConfigError(f"gate_window must be in (0, 1], got {cfg.gate_window}")
    if cfg.output:
        check_output(cfg.output, (".png",), "--output")
    if len(runs) > 1:
        return plot_comparison(runs, cfg.labels or tuple(Path(r).name for r in runs), cfg.output)
    out = plot_run(runs[0], cfg.output)
    m = read_metrics(runs[0])
    if "Gate/entropy" in m:  # beside the learning curves: the run folder, or --output's folder
        gates = out.with_name(out.stem + "_gates.png") if cfg.output else Path(runs[0]) / "gates.png"
        plot_gates(m, gates, cfg.gate_window, Path(runs[0]).name)
    return out


def plot_run(run: str, output: str = "") -> Path:
    """Mean reward, episode length and (on terrain) terrain level against wall time."""
    plt = _plt()
    m = read_metrics(run)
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
    fig.suptitle(f"{Path(run).name}: {int(m['iteration'][-1])} iterations", fontsize=10)
    out = save_figure(fig, Path(output) if output else Path(run) / "learning_curve.png")
    print(f"wrote {out}")
    return out


def gate_table(m: dict[str, list[float]], window: float) -> tuple[list[str], list[list[float]]]:
    """Terrain types and their mean gate weight per expert over the last ``window`` of the iterations."""
    experts = sorted({int(k.rsplit("_", 1)[1]) for k in m if k.startswith("Gate/") and "/expert_" in k})
    start = int(len(m["iteration"]) * (1 - window))
    types, rows = [], []
    for name in TERRAIN_TYPES:
        found = [m.get(f"Gate/{name}/expert_{k}") for k in experts]
        cols = [c for c in found if c is not None]
        if len(cols) < len(found):
            continue
        vals = [[v for v in c[start:] if not math.isnan(v)] for c in cols]
        if all(vals):
            types.append(name)
            rows.append([sum(v) / len(v) for v in vals])
    return types, rows


def plot_gates(m: dict[str, list[float]], out: Path, window: float, title: str) -> Path:
    """The gate's figure: how it routes by terrain and how it uses its experts.

    Left, late in training: the mean gate weight per terrain type and expert, and each expert's load.
    Right, over training: the per-sample gate entropy and the mutual information I(T; E) between the
    terrain category and the gate.
    """
    plt = _plt()
    types, rows = gate_table(m, window)
    start = int(len(m["iteration"]) * (1 - window))
    found = [m.get(f"Gate/load/expert_{k}") for k in range(len(rows[0]) if rows else 0)]
    loads = [c for c in found if c is not None]
    if rows and len(loads) == len(found):  # a last row: every expert's marginal load
        vals = [[v for v in c[start:] if not math.isnan(v)] for c in loads]
        if all(vals):
            types, rows = [*types, "load (all)"], [*rows, [sum(v) / len(v) for v in vals]]
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 3.8), gridspec_kw={"width_ratios": [1.2, 1]})
    if rows:
        im = ax0.imshow(rows, vmin=0.0, vmax=1.0, cmap="viridis", aspect="auto")
        for i, row in enumerate(rows):
            for k, w in enumerate(row):
                ax0.text(k, i, f"{w:.2f}", ha="center", va="center", color="w" if w < 0.6 else "k", fontsize=8)
        ax0.set_xticks(range(len(rows[0])), [f"expert {k}" for k in range(len(rows[0]))])
        ax0.set_yticks(range(len(types)), types)
        fig.colorbar(im, ax=ax0, fraction=0.046)
    ax0.set_title(f"mean gate weight (last {window:.0%} of iterations)")
    k = len(rows[0]) if rows else 4
    ax1.plot(m["iteration"], m["Gate/entropy"], label="per-sample gate entropy")
    if "Gate/mutual_information" in m:
        ax1.plot(m["iteration"], m["Gate/mutual_information"], label="I(terrain category; expert)")
    ax1.axhline(math.log(k), color="gray", ls="--", lw=1, label=f"log {k}")
    ax1.set_xlabel("iteration")
    ax1.set_ylabel("nats")
    ax1.set_title("gate entropy and routing by terrain")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    save_figure(fig, out)
    print(f"wrote {out}")
    return out


def plot_comparison(runs: tuple[str, ...], labels: tuple[str, ...], output: str = "") -> Path:
    """Terrain level and episode length of several runs, against iterations and wall time."""
    plt = _plt()
    data = [read_metrics(r) for r in runs]
    fig, axes = plt.subplots(1, 3, figsize=(15, 3.8))
    for m, label in zip(data, labels, strict=True):
        level = m.get("Curriculum/terrain_level", [math.nan] * len(m["iteration"]))
        axes[0].plot(m["iteration"], level, label=label)
        axes[1].plot([w / 60 for w in m["wall_s"]], level, label=label)
        axes[2].plot(m["iteration"], m["mean_episode_length_s"], label=label)
    for ax, (x, title) in zip(
        axes,
        [
            ("iteration", "mean terrain level by iteration"),
            ("wall time (min)", "mean terrain level by wall time"),
            ("iteration", "mean episode length (s) by iteration"),
        ],
        strict=True,
    ):
        ax.set_xlabel(x)
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    out = save_figure(fig, Path(output) if output else Path(runs[0]).parent / "comparison.png")
    print(f"wrote {out}")
    return out
