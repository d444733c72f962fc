"""PIE's estimator accuracy on held-out rollouts, beside its training curve.

Run:  python analysis/pie_estimators.py --checkpoint RUN/model_N.pt [--envs 64] [--seconds 10] [--level 3]

Walks the checkpoint's policy on an unseen seed (tile protocol, every robot on ``--level``) and prints
the RMSE of the base-velocity, foot-clearance and height-map estimates against the simulator's truth
(beside the RMSE of a zero estimate), then draws the run's estimator losses per iteration from its
metrics.csv. Writes ``<run>/estimators.json`` and ``<run>/estimators.png``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vmts.evaluation.curves import _plt, read_metrics
from vmts.evaluation.estimators import estimator_accuracy
from vmts.measurements import machine_info
from vmts.outputs import atomic_write, atomic_write_text

TERMS = ("velocity", "clearance", "height_map", "next_frame", "kl")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--level", type=int, default=3)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    run = Path(args.checkpoint).parent
    acc = estimator_accuracy(args.checkpoint, args.envs, args.seconds, args.seed, args.level)
    acc["machine"] = machine_info()
    for k in ("velocity_m_s", "clearance_m", "height_map_m"):
        print(f"{k}: RMSE {acc[f'{k}_rmse']:.4f} (zero estimate {acc[f'{k}_zero_estimate_rmse']:.4f})")
    print(json.dumps(acc["settings"]), json.dumps(acc["machine"]))
    atomic_write_text(run / "estimators.json", json.dumps(acc, indent=2) + "\n")
    m = read_metrics(run)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    for term in TERMS:
        if f"loss/pie_{term}" in m:
            ax.semilogy(m["iteration"], m[f"loss/pie_{term}"], label=term)
    ax.set_xlabel("iteration")
    ax.set_ylabel("estimator loss (training batches)")
    ax.set_title(
        f"PIE: held-out RMSE v {acc['velocity_m_s_rmse']:.3f} m/s, clearance {acc['clearance_m_rmse'] * 100:.1f} cm, "
        f"height map {acc['height_map_m_rmse'] * 100:.1f} cm",
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_write(run / "estimators.png", lambda p: fig.savefig(p, dpi=90))
    print(f"wrote {run / 'estimators.json'} and {run / 'estimators.png'}")


if __name__ == "__main__":
    main()
