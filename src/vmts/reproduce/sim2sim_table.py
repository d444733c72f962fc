"""The reproduction's second table: each method on the ``vmts sim2sim`` courses, under both actuator models.

A cell counts the trials in which each obstacle of the course was crossed, in the course's order
(up, then down), and the falls; a course without obstacles counts the trials walked to the end.
Read from the ``summary_<actuator>.json`` files of the ``sim2sim:<method>`` stages.
"""

from __future__ import annotations

import json
from pathlib import Path

from vmts.reproduce.plan import PAPER_TABLE


def course_cell(runs: list[dict]) -> str:
    """One course's trials: ``"3/3, 2/3 (1 fall)"`` per obstacle, or ``"walks 3/3"`` without obstacles."""
    n = len(runs)
    falls = sum(r["fell"] for r in runs)
    if not runs[0]["obstacles"]:
        return f"walks {n - falls}/{n}"
    crossed = ", ".join(
        f"{sum(r['obstacles'][i]['crossed'] for r in runs)}/{n}" for i in range(len(runs[0]["obstacles"]))
    )
    return crossed + (f" ({falls} fall{'s' if falls > 1 else ''})" if falls else "")


def sim2sim_table(summaries: dict[str, dict[str, str]]) -> str:
    """Markdown: a row per method and actuator, a column per course.

    Args:
        summaries: method -> actuator -> path of its ``summary_<actuator>.json``, in the table's order.
    """
    rows: list[tuple[str, str, dict[str, list[dict]]]] = []
    courses: dict[str, None] = {}
    for method, by_actuator in summaries.items():
        for actuator, path in by_actuator.items():
            per_course: dict[str, list[dict]] = {}
            for r in json.loads(Path(path).read_text()):
                per_course.setdefault(r["course"], []).append(r)
                courses.setdefault(r["course"], None)
            rows.append((PAPER_TABLE.get(method, (method,))[0], actuator, per_course))
    head = f"| method | actuator | {' | '.join(courses)} |\n|---|---|{'---|' * len(courses)}\n"
    body = "".join(
        f"| {name} | {actuator} | " + " | ".join(course_cell(runs[c]) if c in runs else "" for c in courses) + " |\n"
        for name, actuator, runs in rows
    )
    return head + body
