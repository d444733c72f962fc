"""Seconds per iteration of the reproduction's training stages, each built exactly as ``vmts reproduce`` builds it.

Run:  python benchmarks/reproduce_budget.py [--preset cpu] [--iters 8] [--stages train:pie sim2sim:blind]
      python benchmarks/reproduce_budget.py --out results/reproduce_budget.json

Each stage's fresh run (``vmts.reproduce.plan.train_cfg_for``: the preset's robots, the method's
networks; a student from the committed recipe teacher of its kind) trains ``--iters`` iterations
after one warm-up iteration, in one process, one stage after another, with nothing else on the
machine. Printed and written: the mean collection and update seconds, their sum (s/it) and the
wall time of the stage's whole budget at that rate, beside the rate ``vmts.reproduce.budget``
quotes for it. A fresh run's first iterations are the cheap end (its robots fall early and often;
a curriculum lifts them to dearer terrain later), so the long recipe runs are the better figure
where one exists; this measures the stages without one (PIE) and checks the others' ratios.
A ``sim2sim:<method>`` stage is timed whole (export, every course under both actuator models) on
the committed recipe checkpoint of its method.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from training_rate import timed_training

from vmts.measurements import default_out, write_results
from vmts.reproduce.budget import COSTS
from vmts.reproduce.plan import REPRODUCE_PRESETS, ReproducePreset, Stage, stages, train_cfg_for
from vmts.reproduce.run import walk_courses

RECIPE_TEACHERS = {
    "vmts_teacher": "results/teachers/recipe/vmts_teacher/model_2731.pt",
    "ts_teacher": "results/teachers/recipe/ts_teacher/model_3760.pt",
}
"""The teacher each student stage distils here (the reproduction distils its own)."""
RECIPE_POLICIES = {
    "blind": "results/teachers/recipe/blind/model_4307.pt",
    "vmts_student": "results/students/recipe/vmts_student/model_1742.pt",
}
"""The checkpoints a ``sim2sim:<method>`` stage is timed with."""


def time_sim2sim(stage: Stage, p: ReproducePreset) -> dict:
    """Wall seconds of a whole ``sim2sim:<method>`` stage on the recipe checkpoint of its method."""
    if stage.method not in RECIPE_POLICIES:
        raise SystemExit(f"no recipe checkpoint to time {stage.name} with; expected one of {sorted(RECIPE_POLICIES)}")
    state = {"stages": {f"train:{stage.method}": {"outputs": {"checkpoint": RECIPE_POLICIES[stage.method]}}}}
    with tempfile.TemporaryDirectory() as root:
        start = time.perf_counter()
        walk_courses(stage, p, state, Path(root))
        wall = time.perf_counter() - start
    quoted = COSTS.get(p.name, {}).get(stage.name)
    return {
        "stage": stage.name,
        "checkpoint": RECIPE_POLICIES[stage.method],
        "wall_s": round(wall, 1),
        "quoted_s": None if quoted is None else [quoted.low_s, quoted.high_s],
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="cpu", choices=sorted(REPRODUCE_PRESETS))
    ap.add_argument("--iters", type=int, default=8)
    ap.add_argument("--stages", nargs="+", default=None, help="default: every training stage")
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    p = REPRODUCE_PRESETS[args.preset]
    plan = [s for s in stages(p) if s.name.startswith(("train:", "sim2sim:"))]
    names = [s.name for s in plan]
    chosen = args.stages or [n for n in names if n.startswith("train:")]
    unknown = [n for n in chosen if n not in names]
    if unknown:
        raise SystemExit(f"unknown --stages {unknown}; expected some of {names}")
    if args.iters < 1:
        raise SystemExit(f"--iters must be >= 1, got {args.iters}")
    rows = []
    for s in (s for s in plan if s.name in chosen):
        if s.name.startswith("sim2sim:"):
            rows.append(time_sim2sim(s, p))
            print(f"{s.name:28s} {rows[-1]['wall_s']} s  (quoted {rows[-1]['quoted_s']})", flush=True)
            continue
        cfg = train_cfg_for(s, p, RECIPE_TEACHERS.get(s.teacher, ""))
        rate, _ = timed_training(cfg, args.iters)
        s_per_it = rate["collect_s"] + rate["update_s"]
        quoted = COSTS.get(p.name, {}).get(s.name)
        row = {
            "stage": s.name,
            "num_envs": cfg.env.num_envs,
            **rate,
            "s_per_it": round(s_per_it, 3),
            "budget_iterations": s.iterations,
            "budget_minutes": round(s_per_it * s.iterations / 60, 1),
            "quoted_s_per_it": None if quoted is None else [quoted.low_s, quoted.high_s],
        }
        rows.append(row)
        print(
            f"{s.name:28s} {cfg.env.num_envs:5d} robots  collect {rate['collect_s']:.2f} s  update "
            f"{rate['update_s']:.2f} s  = {s_per_it:.2f} s/it  ({s.iterations} its: {row['budget_minutes']} min; "
            f"quoted {row['quoted_s_per_it']})",
            flush=True,
        )
    settings = {"preset": p.name, "iters": args.iters, "warm_up_iterations": 1, "teachers": RECIPE_TEACHERS}
    write_results(args.out, settings, stages=rows)


if __name__ == "__main__":
    main()
