"""Re-count the obstacles crossed in ``vmts sim2sim`` JSONs and tables under today's crossing rule.

Run:  python analysis/sim2sim_rescore.py TABLE.md [TABLE.md ...]

``vmts sim2sim`` counts an obstacle as crossed when the base has passed 0.3 m beyond its end *and*
the robot has not fallen within ``HOLD_S`` (1 s) after that (``vmts.deploy.sim2sim.held_crossings``).
Before, passing was enough, so a robot that tumbled over a step's edge was counted as crossing it
in the moment before its fall. Every per-trial JSON keeps the time its base passed each obstacle
(``obstacles[i].time_s``) and the time of its fall (``time_s`` with ``fell``), so the rule can be
applied to runs made before it without running them again.

For each table (a ``table.md`` of ``analysis/sim2sim_table.py``, or a file of its rows), the script
rewrites the JSONs of its folder in place (per-trial and ``summary_<actuator>.json``), rebuilds each
row's "obstacles crossed" cell from them, notes the rule under the table, and prints each cell that
changed.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sim2sim_table import crossed_cell, policy_folder  # this folder is on the path, as `python analysis/...` puts it

from vmts.deploy.sim2sim import HOLD_S, held_crossings
from vmts.outputs import atomic_write_text

SUBFOLDERS = {", no depth": "blank", ", camera covered": "covered", "invalid px": "invalid"}
"""What a row's course label adds -> the subfolder ``analysis/sim2sim_table.py`` wrote those runs to."""
NOTE = (
    f"Obstacles crossed: the base 0.3 m past the obstacle's end and no fall within {HOLD_S:g} s after "
    "(re-counted from the JSONs by `analysis/sim2sim_rescore.py`)."
)


def rescore(run: dict) -> bool:
    """Apply the crossing rule to one run's summary dict in place; whether anything changed."""
    passed = {i: o["time_s"] for i, o in enumerate(run["obstacles"]) if o.get("time_s") is not None}
    crossed = held_crossings(passed, run["time_s"] if run["fell"] else None)
    changed = False
    for i, o in enumerate(run["obstacles"]):
        changed |= o["crossed"] != (i in crossed)
        o["crossed"] = i in crossed
    run["crossed"] = len(crossed)
    return changed


def rescore_folder(folder: Path) -> None:
    """Rescore every sim2sim JSON directly in ``folder``, rewriting those that change."""
    for path in sorted(folder.glob("*.json")):
        data = json.loads(path.read_text())
        runs = data if isinstance(data, list) else [data]
        if not all(isinstance(r, dict) and "obstacles" in r and "fell" in r for r in runs):
            continue
        if any([rescore(r) for r in runs]):  # a list: every run is rescored
            atomic_write_text(path, json.dumps(data, indent=2) + "\n")


def row_cell(folder: Path, course: str, actuator: str) -> str | None:
    """The "obstacles crossed" cell of one row from its per-trial JSONs, or None where there are none."""
    name, sub = course, None
    for marker, subfolder in SUBFOLDERS.items():
        if marker in course:
            name, sub = course.split(",")[0], subfolder
    where = folder / sub if sub else folder
    runs = [json.loads(p.read_text()) for p in sorted(where.glob(f"{name}_{actuator}*.json"))]
    runs = [r for r in runs if isinstance(r, dict) and r.get("course") == name]
    return crossed_cell(runs) if runs else None


def rescore_table(table: Path) -> list[str]:
    """Rescore the runs behind ``table`` and rewrite its crossed cells; the changes, one line each."""
    lines = table.read_text().splitlines()
    root, changes, folders = table.parent, [], set()
    for k, line in enumerate(lines):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 4 or cells[1] not in ("servo", "pd_1khz"):
            continue
        label, actuator, course = cells[0], cells[1], cells[2]
        folder = policy_folder(root, label)
        for f in (folder, *(folder / s for s in SUBFOLDERS.values())):
            if f.is_dir() and f not in folders:
                folders.add(f)
                rescore_folder(f)
        new = row_cell(folder, course, actuator)
        if new is not None and new != cells[3]:
            changes.append(f"{table}: {label} / {actuator} / {course}: {cells[3]} -> {new}")
            cells[3] = new
            lines[k] = "| " + " | ".join(cells) + " |"
    text = "\n".join(lines) + "\n"
    if NOTE not in text:
        text += f"\n{NOTE}\n"
    atomic_write_text(table, text)
    return changes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tables", nargs="+", type=Path)
    args = ap.parse_args()
    for table in args.tables:
        if not table.is_file():
            raise SystemExit(f"{table}: no such table (a table.md of analysis/sim2sim_table.py)")
        changes = rescore_table(table)
        print("\n".join(changes) if changes else f"{table}: unchanged")


if __name__ == "__main__":
    main()
