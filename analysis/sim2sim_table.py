"""``vmts sim2sim`` of the committed VMTS student and Blind on every shipped course, both actuator models.

Run:  python analysis/sim2sim_table.py [--trials 3] [--out results/deploy/sim2sim]

Exports each checkpoint, runs ``vmts sim2sim --course all --actuator A --trials T`` for A in servo
and pd_1khz (depth from MuJoCo's renderer; ``--depth raycast`` without OpenGL) and writes
``table.md``: per course, in how many trials each obstacle was crossed, the falls, and the mean
distance, velocity error and foot clearance over the trials, beside the per-trial JSONs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from vmts.measurements import machine_info
from vmts.outputs import atomic_write_text

POLICIES = {
    "VMTS student": "results/students/vmts_student/model_600.pt",
    "Blind": "results/teachers/blind/model_1400.pt",
}
VMTS = [sys.executable, "-m", "vmts.cli"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("logs/benchmarks/sim2sim"))
    ap.add_argument("--depth", default="renderer")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--video", action="store_true", help="also write the videos (large)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    rows = [
        "| policy | actuator | course | obstacles crossed (of trials) | falls | distance (m) | vel. error (m/s) "
        "| clearance (cm) |"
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
            cmd += ["--depth", args.depth, "--trials", str(args.trials), "--output", str(folder)]
            cmd += [] if args.video else ["--no-video"]
            print(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout, end="")
            runs = json.loads((folder / f"summary_{actuator}.json").read_text())
            for course in dict.fromkeys(r["course"] for r in runs):
                rs = [r for r in runs if r["course"] == course]
                n = len(rs)
                crossed = (
                    ", ".join(
                        f"{o['label']} {sum(r['obstacles'][i]['crossed'] for r in rs)}/{n}"
                        for i, o in enumerate(rs[0]["obstacles"])
                    )
                    or "-"
                )
                falls = [f"{r['time_s']:.1f} s {r['fall_cause']}" for r in rs if r["fell"]]
                clear = [r["foot_clearance_m"] for r in rs if r["foot_clearance_m"]]
                fell = f"{len(falls)}/{n}" + (f" ({'; '.join(falls)})" if falls else "")
                dist = sum(r["distance_m"] for r in rs) / n
                err = sum(r["lin_vel_error_m_s"] for r in rs) / n
                cm = f"{100 * sum(clear) / len(clear):.1f}" if clear else "-"
                rows.append(f"| {label} | {actuator} | {course} | {crossed} | {fell} | {dist:.2f} | {err:.3f} | {cm} |")
    text = "\n".join(rows) + f"\n\n{time.perf_counter() - t0:.0f} s on {machine_info()}\n"
    atomic_write_text(args.out / "table.md", text)
    print(text)


if __name__ == "__main__":
    main()
