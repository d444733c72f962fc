"""Why robots fall: the termination causes of ``vmts eval`` JSONs, overall and per terrain type.

Run:  vmts eval --checkpoint RUN/model_1400.pt --terrain-level 6 --num-envs 140 --num-seeds 3 \\
          --output results/teachers/fall_causes/NAME_level6.json        (one per policy, ~2 min each)
      python analysis/fall_causes.py --evals results/teachers/fall_causes/*_level6.json \\
          [--out results/teachers/fall_causes/table.md]

Every eval JSON's ``fell_by_<cause>`` is the share of its robots that fell with that cause true
(``vmts.envs.terminations.TERMINATION_CAUSES``; a fall can have several, so the shares of a row can
sum to more than the share that fell). Prints, per JSON (label: its file name up to ``_level``), the
survival time, the share that fell and the share per cause over all robots, then survival (s) /
share fallen by tilt per terrain type, with each JSON's settings.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vmts.envs.terminations import TERMINATION_CAUSES
from vmts.outputs import atomic_write_text


def label(path: Path) -> str:
    """``vmts_teacher_level6.json`` -> ``vmts_teacher``."""
    return path.stem.split("_level")[0]


def tables(evals: dict[str, dict]) -> str:
    """Markdown: the overall causes of every eval, then survival / fallen by tilt per terrain type."""
    lines = [
        "| policy | survival (s) | fell | " + " | ".join(f"fell by {c}" for c in TERMINATION_CAUSES) + " |",
        "|---" * (3 + len(TERMINATION_CAUSES)) + "|",
    ]
    for name, d in evals.items():
        p = d["policy"]
        missing = [c for c in TERMINATION_CAUSES if f"fell_by_{c}" not in p]
        if missing:
            raise ValueError(f"eval of {name!r} has no fell_by_{missing[0]}: written before vmts reported causes")
        shares = " | ".join(f"{p[f'fell_by_{c}']:.2f}" for c in TERMINATION_CAUSES)
        lines.append(f"| {name} | {p['survival_time_s']:.1f} | {1.0 - p['survival_fraction']:.2f} | {shares} |")
    types = list(next(iter(evals.values()))["policy"].get("per_terrain_type", {}))
    if types:
        lines += ["", "| policy | " + " | ".join(types) + " |", "|---" * (1 + len(types)) + "|"]
        for name, d in evals.items():
            per = d["policy"]["per_terrain_type"]
            cells = [f"{per[t]['survival_time_s']:.1f} s / {per[t]['fell_by_tilt']:.2f}" for t in types]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--evals", nargs="+", required=True, help="eval JSONs written by vmts eval --output")
    ap.add_argument("--out", default="", help="also write the tables here (markdown)")
    args = ap.parse_args()
    evals = {label(Path(f)): json.loads(Path(f).read_text()) for f in args.evals}
    text = tables(evals)
    for name, d in evals.items():
        s = d["settings"]
        text += (
            f"\n{name}: {d['checkpoint']} (iteration {d['iteration']}), level {s['terrain_level']}, "
            f"{s['num_envs']} robots, {s['duration_s']:.0f} s, seeds {d['seeds']}, on {d['machine']}"
        )
    print(text)
    if args.out:
        atomic_write_text(args.out, text + "\n")


if __name__ == "__main__":
    main()
