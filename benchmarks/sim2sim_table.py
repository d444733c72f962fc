"""``vmts sim2sim`` of the committed VMTS student and Blind on every shipped course, both actuator models.

Run:  python benchmarks/sim2sim_table.py [--out results/deploy/sim2sim]

Exports each checkpoint, runs ``vmts sim2sim --course all --actuator A`` for A in servo and
pd_1khz (depth from MuJoCo's renderer where OpenGL is available, else its ray casting) and writes
``table.md`` (distance, obstacles crossed, fall, velocity error, clearance per course) beside the
per-course JSONs and videos.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from machine import machine_info

from vmts.outputs import atomic_write_text

POLICIES = {
    "VMTS student": "results/students/vmts_student/model_600.pt",
    "Blind": "results/teachers/blind/model_1400.pt",
}
VMTS = [sys.executable, "-m", "vmts.cli"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("results/deploy/sim2sim"))
    ap.add_argument("--depth", default="renderer")
    ap.add_argument("--video", action="store_true", help="also write the videos (large)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    rows = [
        "| policy | actuator | course | distance (m) | obstacles crossed | fall | vel. error (m/s) | clearance (cm) |"
    ]
    rows.append("|---|---|---|---|---|---|---|---|")
    for label, ckpt in POLICIES.items():
        folder = args.out / label.lower().replace(" ", "_")
        export = folder / "export"
        subprocess.run(
            [*VMTS, "export", "--checkpoint", ckpt, "--output", str(export)], check=True, capture_output=True
        )
        for actuator in ("servo", "pd_1khz"):
            cmd = [*VMTS, "sim2sim", "--policy", str(export), "--course", "all", "--actuator", actuator]
            cmd += ["--depth", args.depth, "--output", str(folder)] + ([] if args.video else ["--no-video"])
            print(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout, end="")
            for r in json.loads((folder / f"summary_{actuator}.json").read_text()):
                crossed = ", ".join(o["label"] for o in r["obstacles"] if o["crossed"]) or "-"
                n = len(r["obstacles"])
                fall = f"{r['time_s']:.1f} s, {r['fall_cause']}" if r["fell"] else "no"
                clear = f"{r['foot_clearance_m'] * 100:.1f}" if r["foot_clearance_m"] else "-"
                rows.append(
                    f"| {label} | {actuator} | {r['course']} | {r['distance_m']:.2f} | {r['crossed']}/{n}: {crossed} "
                    f"| {fall} | {r['lin_vel_error_m_s']:.3f} | {clear} |"
                )
    text = "\n".join(rows) + f"\n\n{time.perf_counter() - t0:.0f} s on {machine_info()}\n"
    atomic_write_text(args.out / "table.md", text)
    print(text)


if __name__ == "__main__":
    main()
