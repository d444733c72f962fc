"""Does the student use its camera? Its eval with real depth, with a blinded camera and with flat ground seen.

Run:  python analysis/camera_ablation.py [--run results/students/vmts_student] [--levels 0 6]

Reads ``eval_level<L>.json`` (real depth), ``eval_level<L>_far_depth.json`` (``vmts eval --depth far``:
every pixel at the far clip) and ``eval_level<L>_flat_depth.json`` (``--depth flat``: the image of flat
ground under the same camera) and prints velocity error (m/s) / survival (s) per terrain type.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

MODES = (("", "real depth"), ("_far_depth", "blinded (far clip)"), ("_flat_depth", "flat ground seen"))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", default="results/students/vmts_student")
    ap.add_argument("--levels", nargs="+", type=int, default=[0, 6])
    args = ap.parse_args()
    run = Path(args.run)
    for level in args.levels:
        evals = [json.loads((run / f"eval_level{level}{suffix}.json").read_text()) for suffix, _ in MODES]
        print(f"\nlevel {level}: lin. velocity error (m/s) / survival (s of {evals[0]['settings']['duration_s']:.0f})")
        print("| type | " + " | ".join(label for _, label in MODES) + " |")
        print("|---" * (len(MODES) + 1) + "|")
        for t in [*evals[0]["policy"]["per_terrain_type"], "all"]:
            cells = []
            for e in evals:
                m = e["policy"] if t == "all" else e["policy"]["per_terrain_type"][t]
                cells.append(f"{m['lin_vel_error_m_s']:.3f} / {m['survival_time_s']:.1f} s")
            print(f"| {t} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
