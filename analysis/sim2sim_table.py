"""``vmts sim2sim`` of policies on every shipped course, both actuator models, and a blank depth stream.

Run:  python analysis/sim2sim_table.py [--policies "LABEL=model_N.pt" ...] [--trials 3] [--out DIR]
          [--invalid-pixel-prob P] [--covered] [--course NAME] [--teacher-frictions F ...]

Exports each checkpoint, runs ``vmts sim2sim --course all --actuator A --trials T`` for A in servo
and pd_1khz (depth from MuJoCo's renderer; ``--depth raycast`` without OpenGL), and for a policy with
a camera ``--course flat`` with ``--blank-depth-s 2 4`` (2 s without a single valid pixel), and writes
``table.md``: per course, in how many trials each obstacle was crossed, the falls, and the mean
distance, velocity error, foot clearance and swing apexes over the trials, beside the per-trial
JSONs. ``--invalid-pixel-prob P`` runs every course again with that share of each frame's pixels sent
as 0; ``--covered`` again with no depth at all (a camera policy as a blind one), or for a teacher
with a height map of flat ground (``--teacher-map flat``). A teacher walks on the scene's truth;
``--teacher-frictions F ...`` runs it again told each friction coefficient F instead of the scene's
(``--teacher-friction``: what it does on ground it believes more or less slippery). ``--course``: one
course instead of all.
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

POLICIES = [
    "VMTS student=results/students/vmts_student/model_600.pt",
    "Blind=results/teachers/blind/model_1400.pt",
]
ACTUATORS = ("servo", "pd_1khz")
BLANK_S = ("2", "4")
"""The blank-stream window of the flat course (s)."""
VMTS = [sys.executable, "-m", "vmts.cli"]
APEX_KEYS = ("foot_clearance_before_obstacles_m", "foot_clearance_away_m")
"""The sim2sim JSON's mean swing apex in the approach to an obstacle and away from every obstacle (m)."""


def _mean_cm(values: list[float | None]) -> str:
    """Mean (cm) of the trials' values that exist; "-" where none does."""
    got = [v for v in values if v is not None]
    return f"{100 * sum(got) / len(got):.1f}" if got else "-"


def policy_folder(out: Path, label: str) -> Path:
    """The folder under ``out`` of one policy's runs (its export and per-trial JSONs)."""
    return out / label.lower().replace(" ", "_")


def crossed_cell(runs: list[dict]) -> str:
    """The table's "obstacles crossed" cell of one course's trials: each obstacle with the trials that crossed it."""
    n = len(runs)
    obstacles = runs[0]["obstacles"]
    cells = [f"{o['label']} {sum(r['obstacles'][i]['crossed'] for r in runs)}/{n}" for i, o in enumerate(obstacles)]
    return ", ".join(cells) or "-"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("logs/benchmarks/sim2sim"))
    ap.add_argument("--depth", default="renderer")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--video", action="store_true", help="also write the videos (large)")
    ap.add_argument("--policies", nargs="+", default=POLICIES, help="LABEL=CHECKPOINT pairs")
    ap.add_argument("--invalid-pixel-prob", type=float, default=0.0, help="camera policies: also every course so")
    ap.add_argument(
        "--covered",
        action="store_true",
        help="also every course with no depth at all (camera policies) or a map of flat ground (teachers)",
    )
    ap.add_argument("--course", default="all", help="a shipped course, or all of them")
    ap.add_argument(
        "--teacher-frictions",
        type=float,
        nargs="*",
        default=[],
        help="teachers: also each course told each of these friction coefficients",
    )
    args = ap.parse_args()
    policies = dict(p.split("=", 1) for p in args.policies)
    t0 = time.perf_counter()
    rows = [
        "| policy | actuator | course | obstacles crossed (of trials) | falls | distance (m) | vel. error (m/s) "
        "| clearance (cm) | apex before obstacles / away (cm) |"
    ]
    rows.append("|---|---|---|---|---|---|---|---|---|")
    for label, ckpt in policies.items():
        folder = policy_folder(args.out, label)
        export = folder / "export"
        subprocess.run(
            [*VMTS, "export", "--checkpoint", ckpt, "--output", str(export)], check=True, capture_output=True
        )
        meta = json.loads((export / "policy.json").read_text())
        has_camera = meta.get("depth") is not None
        # (actuator, courses, extra options, subfolder, what the row's label adds)
        sittings = [(a, args.course, (), "", "") for a in ACTUATORS]
        if has_camera:
            blank = ("--blank-depth-s", *BLANK_S)
            sittings += [(a, "flat", blank, "blank", f", no depth {BLANK_S[0]}-{BLANK_S[1]} s") for a in ACTUATORS]
            if args.invalid_pixel_prob > 0:
                bad = ("--invalid-pixel-prob", str(args.invalid_pixel_prob))
                what = f", {args.invalid_pixel_prob:.0%} invalid px"
                sittings += [(a, args.course, bad, "invalid", what) for a in ACTUATORS]
            if args.covered:
                covered = ("--blank-depth-s", "0", "1000")
                sittings += [(a, args.course, covered, "covered", ", camera covered") for a in ACTUATORS]
        if args.covered and "height_map" in meta.get("privileged", {}):  # a teacher: its map of flat ground
            flat = ("--teacher-map", "flat")
            sittings += [(a, args.course, flat, "flat_map", ", map flat") for a in ACTUATORS]
        if meta.get("privileged"):  # a teacher: told other frictions than the scene's
            for f in args.teacher_frictions:
                told = ("--teacher-friction", str(f))
                sittings += [(a, args.course, told, f"friction_{f:g}", f", told friction {f:g}") for a in ACTUATORS]
        for actuator, courses, extra, sub, suffix in sittings:
            where = folder / sub if sub else folder
            cmd = [*VMTS, "sim2sim", "--policy", str(export), "--course", courses, "--actuator", actuator]
            cmd += ["--depth", args.depth, "--trials", str(args.trials), "--output", str(where), *extra]
            cmd += [] if args.video else ["--no-video"]
            print(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout, end="")
            runs = json.loads((where / f"summary_{actuator}.json").read_text())
            for r in runs:
                r["course"] += suffix
            for course in dict.fromkeys(r["course"] for r in runs):
                rs = [r for r in runs if r["course"] == course]
                n = len(rs)
                crossed = crossed_cell(rs)
                falls = [f"{r['time_s']:.1f} s {r['fall_cause']}" for r in rs if r["fell"]]
                clear = [r["foot_clearance_m"] for r in rs if r["foot_clearance_m"]]
                fell = f"{len(falls)}/{n}" + (f" ({'; '.join(falls)})" if falls else "")
                dist = sum(r["distance_m"] for r in rs) / n
                err = sum(r["lin_vel_error_m_s"] for r in rs) / n
                cm = f"{100 * sum(clear) / len(clear):.1f}" if clear else "-"
                apex = " / ".join(_mean_cm([r.get(k) for r in rs]) for k in APEX_KEYS)
                rows.append(
                    f"| {label} | {actuator} | {course} | {crossed} | {fell} | {dist:.2f} | {err:.3f} | {cm} | {apex} |"
                )
    text = "\n".join(rows) + f"\n\n{time.perf_counter() - t0:.0f} s on {machine_info()}\n"
    atomic_write_text(args.out / "table.md", text)
    print(text)


if __name__ == "__main__":
    main()
