"""Learning curves and training speed of runs made with two versions of the code, side by side.

Run:  python analysis/learning_parity.py --runs BEFORE_RUN_DIR AFTER_RUN_DIR [...] --labels before after [...]
          [--out results/training_loop/learning_parity.json]

Each run folder's ``metrics.csv`` (written by ``vmts train``) gives the mean episode length over
windows of iterations and the mean collection time, update time and samples/s over all iterations
but the first (the warm-up). Runs that share a seed and differ only in the code show whether a
change of speed changed what is learned: with the same seed, the curves of two versions that compute
the same thing stay within the spread that other seeds of one version show. The figure (``.png``
beside ``--out``) draws the episode-length curves.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from vmts.evaluation.curves import read_metrics as vmts_read_metrics
from vmts.measurements import write_results


def read_metrics(run: Path) -> dict[str, np.ndarray]:
    """Columns of a run folder's ``metrics.csv`` or ``.csv.gz`` (the newest run inside ``run`` if it holds several)."""
    files = sorted(run.glob("**/metrics.csv*"), key=lambda p: p.parent)
    if not files:
        raise SystemExit(f"no metrics.csv under {run}")
    m = vmts_read_metrics(files[-1].parent)
    keys = ("iteration", "mean_episode_length_s", "collect_s", "learn_s", "samples_per_s")
    return {k: np.array(m[k]) for k in keys}


def summarize(m: dict[str, np.ndarray], window: int) -> dict:
    ep = m["mean_episode_length_s"]
    windows = {}
    for start in range(0, len(ep), window):
        part = ep[start : start + window]
        part = part[np.isfinite(part)]
        if part.size:
            windows[f"{start + 1}-{start + len(ep[start : start + window])}"] = round(float(part.mean()), 3)
    rest = slice(1, None)  # the first iteration is the warm-up
    return {
        "iterations": int(m["iteration"][-1]),
        "episode_length_s_by_window": windows,
        "final_episode_length_s": round(float(ep[-10:][np.isfinite(ep[-10:])].mean()), 3),
        "collect_s": round(float(m["collect_s"][rest].mean()), 3),
        "update_s": round(float(m["learn_s"][rest].mean()), 3),
        "samples_per_s": round(float(m["samples_per_s"][rest].mean())),
    }


def plot(curves: dict[str, dict[str, np.ndarray]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for label, m in curves.items():
        ax.plot(m["iteration"], m["mean_episode_length_s"], label=label, lw=1.2)
    ax.set_xlabel("iteration")
    ax.set_ylabel("mean episode length (s)")
    ax.set_title("Episode length over training, by code version and seed")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="+", required=True, help="run folders (or folders holding one run each)")
    ap.add_argument("--labels", nargs="+", required=True)
    ap.add_argument("--window", type=int, default=25, help="iterations per window of the episode-length means")
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    if len(args.labels) != len(args.runs):
        ap.error(f"--labels needs one label per run: {len(args.runs)} runs, {len(args.labels)} labels")
    curves = {label: read_metrics(Path(run)) for label, run in zip(args.labels, args.runs, strict=True)}
    rows = {}
    for label, m in curves.items():
        r = summarize(m, args.window)
        rows[label] = r
        print(
            f"{label:12s} {r['iterations']} its | {r['samples_per_s']:6d} samples/s (collect {r['collect_s']} s, "
            f"update {r['update_s']} s) | episode length by window: "
            + " ".join(f"{v:.2f}" for v in r["episode_length_s_by_window"].values())
        )
    if args.out:
        write_results(args.out, {"runs": args.runs, "labels": args.labels, "window": args.window}, runs=rows)
        plot(curves, Path(args.out).with_suffix(".png"))
        print(f"wrote {Path(args.out).with_suffix('.png')}")


if __name__ == "__main__":
    main()
