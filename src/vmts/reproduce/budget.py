"""What a reproduction will cost before it starts: each stage's measured seconds per iteration and its wall time.

``vmts reproduce --dry-run`` prints, for every stage, its budget, its robots and its wall time
estimated from what runs of the same config measured on the machine the preset is sized for (a
range where several runs were measured), and the totals: what is left and what the whole takes.
Once a stage has run, the line says beside its estimate what it took on its own clock; a training
stage cut part-way (a stop between sessions) says how far it got and what its remaining iterations
take at the rate it has run at, which is what the time left then counts.
A preset without measurements (the GPU preset: no GPU has measured it here yet) prints its budgets,
says that its times are unknown here, and beside them what its trainings would take at the rates the
paper reports for its own GPU (:data:`PAPER_GPU`): a line, not a promise.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from vmts.reproduce.plan import ReproducePreset, Stage, stage_robots


@dataclass(frozen=True)
class Cost:
    """Measured wall time of one unit of a stage: a training iteration (s) or a whole evaluation (s)."""

    low_s: float
    high_s: float
    source: str
    """The runs that measured it (committed under ``results/``)."""


_STUDENTS = Cost(
    2.79,
    3.22,
    "results/students/recipe/vmts_student_latency0, _s1, _s2: 1120-1290 iterations of 256 robots in 60 min"
    " (the students' recipe)",
)
_STUDENT_EVAL = Cost(594.0, 594.0, "results/students/recipe/vmts_student_bt025: its protocol evaluation, 9.9 min")

_CAMERA_COURSES = Cost(38.0, 38.0, "results/reproduce_budget.json: the stage on the recipe's VMTS student")

CPU_COSTS: dict[str, Cost] = {
    "train:vmts_teacher": Cost(2.59, 2.59, "results/teachers/recipe/vmts_teacher: 2731 its of 1024 robots in 118 min"),
    "train:ts_teacher": Cost(1.92, 1.92, "results/teachers/recipe/ts_teacher: 3760 its of 1024 robots in 120 min"),
    "train:blind": Cost(1.67, 1.67, "results/teachers/recipe/blind: 4307 its of 1024 robots in 120 min"),
    "train:pie": Cost(
        6.0,
        7.7,
        "results/paper_v2/runs/pie: 6.0-7.7 s/it (means of 200-iteration stretches) over its first 1418 iterations",
    ),
    "train:vmts_student": _STUDENTS,
    "train:vmts_student_no_bt": _STUDENTS,
    "train:vmts_student_no_moe": _STUDENTS,
    "train:ts_student": _STUDENTS,
    "eval:blind": Cost(298.0, 298.0, "results/paper/reproduce.json: Blind (and the zero-action reference)"),
    "eval:pie": Cost(764.0, 764.0, "results/paper/reproduce.json: PIE's evaluation"),
    "eval:ts_student": _STUDENT_EVAL,
    "eval:vmts_student": _STUDENT_EVAL,
    "eval:vmts_student_no_bt": _STUDENT_EVAL,
    "eval:vmts_student_no_moe": _STUDENT_EVAL,
    "sim2sim:blind": Cost(16.5, 16.5, "results/reproduce_budget.json: the stage on Blind's recipe checkpoint"),
    "sim2sim:pie": _CAMERA_COURSES,
    "sim2sim:ts_student": _CAMERA_COURSES,
    "sim2sim:vmts_student": _CAMERA_COURSES,
    "sim2sim:vmts_student_no_bt": _CAMERA_COURSES,
    "sim2sim:vmts_student_no_moe": _CAMERA_COURSES,
    "report": Cost(37.0, 37.0, "results/paper/reproduce.json: the report stage"),
}
"""The CPU preset's costs on a 2-core x86-64 machine with nothing else running: per training
iteration for ``train:`` stages, per call for the others."""

COSTS: dict[str, dict[str, Cost]] = {"cpu": CPU_COSTS}
"""Measured costs of each preset ({} where none has been measured)."""


@dataclass(frozen=True)
class PaperRates:
    """Seconds per training iteration that the paper reports for its own machine."""

    rl_s_per_it: float
    """A run without a camera (the teachers; Blind)."""
    camera_s_per_it: float
    """A run with a depth image per robot and step (the students; PIE, whose rate it does not state)."""
    source: str


PAPER_GPU = PaperRates(
    3 * 3600 / 4000,
    16 * 3600 / 4000,
    "its own rates (an RTX 3090, 8192 robots: a teacher's 4000 iterations in ~3 h, a student's in ~16 h "
    "with Warp ray casting; PIE taken at the students' rate)",
)
"""The paper's implementation section: the only GPU times there are for this system."""


def paper_gpu_seconds(s: Stage) -> float | None:
    """Wall seconds of training stage ``s`` at :data:`PAPER_GPU`'s rates (None for other stages)."""
    if not s.name.startswith("train:"):
        return None
    camera = bool(s.teacher) or s.method == "pie"
    return s.iterations * (PAPER_GPU.camera_s_per_it if camera else PAPER_GPU.rl_s_per_it)


def paper_gpu_training_s(plan: list[Stage]) -> float:
    """Wall seconds of all of ``plan``'s training stages at :data:`PAPER_GPU`'s rates."""
    return sum(paper_gpu_seconds(s) or 0.0 for s in plan)


def stage_seconds(s: Stage, preset: ReproducePreset) -> tuple[float, float] | None:
    """(low, high) wall seconds of stage ``s`` under ``preset``, or None when it was never measured."""
    cost = COSTS.get(preset.name, {}).get(s.name)
    if cost is None:
        return None
    units = s.iterations if s.name.startswith("train:") else 1
    return cost.low_s * units, cost.high_s * units


@dataclass(frozen=True)
class Progress:
    """How far a stage that has run got, on its own clock."""

    wall_s: float
    """Wall seconds it ran (a training: its run's clock, summed over the sessions it was resumed in)."""
    iterations: int | None = None
    """Training iterations done (None for the other stages)."""


def _span(low: float, high: float, digits: int = 0) -> str:
    a, b = f"{low:.{digits}f}", f"{high:.{digits}f}"
    return a if a == b else f"{a}-{b}"


def _hours(low_s: float, high_s: float) -> str:
    """``"93-101 min"``, with hours beside from 90 minutes on; seconds under a minute."""
    if high_s < 60:
        return _span(low_s, high_s) + " s"
    minutes = _span(low_s / 60, high_s / 60) + " min"
    return f"{minutes} ({_span(low_s / 3600, high_s / 3600, 1)} h)" if high_s >= 90 * 60 else minutes


def describe(
    plan: list[Stage], done: set[str], preset: ReproducePreset, progress: Mapping[str, Progress] | None = None
) -> list[str]:
    """The dry run's lines: each stage (done or todo, budget, robots, estimated wall time) and the totals.

    ``progress`` holds what the stages that have run took (finished ones, and trainings cut part-way):
    a finished stage's line adds its time, a cut training's how far it got, and the time left counts
    that training's remaining iterations at its own rate, and the whole counts what has run as it ran.
    Stages never measured are named, and the totals are then of the measured stages only.
    """
    progress = progress or {}
    lines, unknown = [], []
    left, whole = (0.0, 0.0), (0.0, 0.0)
    for s in plan:
        est = stage_seconds(s, preset)
        ran = progress.get(s.name)
        what = f"{s.iterations} iterations of {stage_robots(s, preset)} robots" if s.iterations else ""
        if s.teacher:
            what += f", from the {s.teacher} stage's checkpoint"
        if est is None:
            estimate = "time not measured"
            paper_s = paper_gpu_seconds(s) if preset.train_preset == "gpu" else None
            if paper_s is not None:
                estimate += f" (the paper's GPU: ~{_hours(paper_s, paper_s)})"
        else:
            estimate = "~" + _hours(*est)
        when, took = estimate, est
        if s.name in done:
            if ran is not None:
                when, took = f"took {_hours(ran.wall_s, ran.wall_s)}; estimated {estimate}", (ran.wall_s, ran.wall_s)
        elif ran is not None and ran.iterations and s.iterations > ran.iterations:  # a training cut part-way
            rate = ran.wall_s / ran.iterations
            rest = rate * (s.iterations - ran.iterations)
            left = (left[0] + rest, left[1] + rest)
            took = (ran.wall_s + rest, ran.wall_s + rest)
            when = (
                f"{ran.iterations} done in {_hours(ran.wall_s, ran.wall_s)}, {rate:.2f} s/it: ~{_hours(rest, rest)} "
                f"left at that rate; estimated {estimate} for all"
            )
        elif est is not None:
            left = (left[0] + est[0], left[1] + est[1])
        if took is None:
            unknown.append(s.name)
        else:
            whole = (whole[0] + took[0], whole[1] + took[1])
        lines.append(f"{'done' if s.name in done else 'todo'}  {s.name:<30} {what + '; ' if what else ''}{when}")
    costs = COSTS.get(preset.name, {})
    if not costs:
        lines.append(f"wall time: no stage of preset {preset.name!r} has been measured (no estimate)")
        if preset.train_preset == "gpu":
            train = paper_gpu_training_s(plan)
            paper = f"the paper's GPU: trainings ~{_hours(train, train)} at {PAPER_GPU.source}"
            lines.append(paper + " (a line, not a promise)")
        return lines
    without = f", without {', '.join(unknown)} (not measured)" if unknown else ""
    lines.append(f"wall time left: ~{_hours(*left)}; all stages: ~{_hours(*whole)}{without}")
    lines.append("measured by:")
    lines += [f"  {source}" for source in sorted({c.source for c in costs.values()})]
    return lines
