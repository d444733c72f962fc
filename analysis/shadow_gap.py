"""Where does a student stop imitating its teacher on a course? The teacher's actions on the student's states.

Run:  python analysis/shadow_gap.py --runs "LABEL=GLOB" [...] [--bins=LO:HI,LO:HI,...] [--out F.png] [--json F.json]

Each GLOB matches ``vmts sim2sim --shadow TEACHER`` JSONs of one policy (its trials on one course):
per policy step, the mean squared difference between the policy's action and the teacher's on the
same state (DAgger's label). Pools the trials' steps by where the base is against the course's
first obstacle (the bins of :data:`BINS`, m from the obstacle's start), prints and saves each bin's
mean gap, step count and the seconds a trial spends there on average (how fast it goes through), and
draws the gap along the course, the obstacles shaded. ``--bins`` sets other bins (e.g. along a ramp).
"""

from __future__ import annotations

import argparse
import glob
import json
from pathlib import Path

import numpy as np

from vmts.deploy.courses import load_course
from vmts.evaluation.curves import save_figure
from vmts.measurements import default_out
from vmts.outputs import atomic_write_text

BINS: tuple[tuple[float, float], ...] = ((-2.0, -1.0), (-1.0, -0.6), (-0.6, -0.3), (-0.3, 0.0), (0.0, 0.3))
"""Base x relative to the first obstacle's start (m): far, approach, the last 0.6 m in two halves, on it."""


def binned_gap(gaps: np.ndarray, start_m: float, bins: tuple[tuple[float, float], ...] = BINS) -> list[dict]:
    """Mean gap and step count of [S, 2] (base x (m), gap) steps in each bin (m from ``start_m``)."""
    rel = gaps[:, 0] - start_m
    out = []
    for lo, hi in bins:
        sel = (rel >= lo) & (rel < hi)
        out.append(
            {
                "from_m": lo,
                "to_m": hi,
                "steps": int(sel.sum()),
                "gap": float(gaps[sel, 1].mean()) if sel.any() else None,
            }
        )
    return out


def parse_bins(text: str) -> tuple[tuple[float, float], ...]:
    """``"LO:HI,LO:HI,..."`` as ((LO, HI), ...), each LO < HI (m)."""
    bins = []
    for part in text.split(","):
        try:
            lo, hi = (float(v) for v in part.split(":"))
        except ValueError:
            raise argparse.ArgumentTypeError(f"a bin is LO:HI in m, e.g. -0.3:0, got {part!r}") from None
        if not lo < hi:
            raise argparse.ArgumentTypeError(f"a bin needs LO < HI, got {part!r}")
        bins.append((lo, hi))
    return tuple(bins)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", nargs="+", required=True, help="LABEL=GLOB of sim2sim --shadow JSONs")
    ap.add_argument("--out", type=Path, default=Path(default_out("shadow_gap")).with_suffix(".png"))
    ap.add_argument("--json", type=Path, default=None, help="also save the bins here")
    ap.add_argument(
        "--bins", type=parse_bins, default=BINS, help="--bins=LO:HI,...: m of base x from the first obstacle"
    )
    args = ap.parse_args()
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(args.runs), 1, figsize=(9, 2.6 * len(args.runs)), sharex=True, squeeze=False)
    report = {}
    for ax, spec in zip(axes[:, 0], args.runs, strict=True):
        label, pattern = spec.split("=", 1)
        paths = sorted(glob.glob(pattern))
        if not paths:
            raise SystemExit(f"--runs {spec!r}: no file matches {pattern!r}")
        runs = [json.loads(Path(p).read_text()) for p in paths]
        if any(r.get("shadow") is None for r in runs):
            raise SystemExit(f"--runs {spec!r}: a run without --shadow (no gap recorded)")
        course = load_course(runs[0]["course"])
        start = course.obstacles[0].start_m if course.obstacles else 0.0
        pooled = np.concatenate([np.asarray(r["shadow_gap"], dtype=float).reshape(-1, 2) for r in runs])
        bins = binned_gap(pooled, start, args.bins)
        dt = [r["time_s"] / max(len(r["shadow_gap"]), 1) for r in runs]  # s per recorded step
        for b in bins:
            b["seconds_per_run"] = round(b["steps"] * float(np.mean(dt)) / len(runs), 3)
        crossed = sum(r["crossed"] for r in runs)
        report[label] = {
            "runs": paths,
            "crossed": crossed,
            "obstacles": sum(len(r["obstacles"]) for r in runs),
            "bins": bins,
        }
        cells = ", ".join(
            f"[{b['from_m']:+.1f}, {b['to_m']:+.1f}) {b['gap']:.4f} ({b['steps']}, {b['seconds_per_run']:.1f} s)"
            for b in bins
            if b["gap"] is not None
        )
        print(f"{label}: {len(runs)} runs, {crossed} obstacles crossed; gap by base x from the first obstacle: {cells}")
        for r in runs:
            g = np.asarray(r["shadow_gap"], dtype=float).reshape(-1, 2)
            ax.plot(g[:, 0], g[:, 1], lw=0.8, label=f"trial {r['trial']}" + (" (fell)" if r["fell"] else ""))
        for ob in course.obstacles:
            ax.axvspan(ob.start_m, max(ob.end_m, ob.start_m + 0.02), color="tab:orange", alpha=0.25)
        ax.set_yscale("log")
        ax.set_ylabel("action gap (MSE)")
        ax.set_title(f"{label}: {runs[0]['course']}, {runs[0]['actuator']}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("base x along the course (m); orange: the obstacles")
    print(f"wrote {save_figure(fig, args.out)}")
    if args.json:
        atomic_write_text(args.json, json.dumps(report, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
