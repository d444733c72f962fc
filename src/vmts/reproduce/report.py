"""The reproduction's outputs: the table (ours beside the paper's), the figures and a one-page report.

Written into the results folder: ``table.md``, ``table.csv``, ``table.json``, ``per_terrain.md``
(survival per terrain type), ``sim2sim.md`` (the courses crossed), ``figures/`` (reward
and terrain-level curves of every run, the Barlow Twins ablation, the MoE gate by terrain type, a
depth strip of the VMTS student on stairs, PIE's estimator errors during training beside their
held-out RMSE), ``pie_estimators.json`` (PIE's estimator RMSE on a held-out rollout) and
``report.md`` with the images and the commands; ``teachers.md``: the two teachers, each on its
students' worlds, and every student's survival as a share of its teacher's.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from vmts.evaluation.curves import _plt, plot_gates, read_metrics, save_figure
from vmts.evaluation.protocol import paired_share
from vmts.outputs import atomic_write_text
from vmts.reproduce.budget import PAPER_GPU, paper_gpu_training_s
from vmts.reproduce.plan import (
    PAPER_TABLE,
    REPRODUCE_PRESETS,
    TABLE_METHODS,
    TEACHER_OF,
    TEACHER_WORLDS,
    ReproducePreset,
    stages,
)
from vmts.reproduce.sim2sim_table import sim2sim_table

METRICS = (
    ("lin_vel_error_m_s", "vel. error (m/s)"),
    ("base_height_error_m", "height error (m)"),
    ("survival_time_s", "survival (s)"),
)
"""The paper's three columns, as the eval JSON names them."""


def stage_wall_s(root: Path, name: str, record: dict) -> float:
    """Wall time (s) of a finished stage.

    A training stage may span several calls (``--resume`` after a stop), and reproduce.json times only
    the last; its run's metrics.csv keeps the training's own clock across them, so that is used where
    it exists.
    """
    if name.startswith("train:"):
        try:
            wall = read_metrics(root / "runs" / name.removeprefix("train:")).get("wall_s", [])
        except ValueError:  # no metrics.csv (moved or pruned): fall back on the stage's record
            wall = []
        if wall and not math.isnan(wall[-1]):
            return wall[-1]
    return float(record["wall_s"])


def _cell(mean: float, ci: float | None, digits: int) -> str:
    return f"{mean:.{digits}f}" + ("" if ci is None else f" ± {ci:.{digits}f}")


def table_rows(root: Path) -> list[dict]:
    """One row per table method (and the zero-action reference): our means and 95% half-widths, the paper's values."""
    rows, zero_row = [], None
    for m in TABLE_METHODS:
        ev = json.loads((root / "eval" / f"{m}.json").read_text())
        name, *paper = PAPER_TABLE[m]
        row: dict = {"method": m, "paper_name": name, "iteration": ev["iteration"], "seeds": len(ev["seeds"])}
        row["duration_s"] = ev["settings"]["duration_s"]
        for (key, _), theirs in zip(METRICS, paper, strict=True):
            row[key] = ev["policy"][key]
            row[f"{key}_ci95"] = ev.get("policy_ci95", {}).get(key)
            row[f"paper_{key}"] = theirs
        row["on_terrain_fraction"] = ev["policy"].get("on_terrain_fraction")
        rows.append(row)
        if m == "blind" and "zero_action" in ev:
            zero = {"method": "zero_action", "paper_name": "(zero action)", "iteration": 0, "seeds": len(ev["seeds"])}
            zero["duration_s"] = row["duration_s"]
            for key, _ in METRICS:
                zero[key] = ev["zero_action"][key]
                zero[f"{key}_ci95"] = ev.get("zero_action_ci95", {}).get(key)
                zero[f"paper_{key}"] = None
            zero["on_terrain_fraction"] = ev["zero_action"].get("on_terrain_fraction")
            zero_row = zero
    if zero_row is not None:
        rows.append(zero_row)
    return rows


def _interval(row: dict, key: str) -> tuple[float, float]:
    """(low, high) of a row's 95% interval of ``key`` (the mean alone when it has no interval)."""
    half = row.get(f"{key}_ci95") or 0.0
    return row[key] - half, row[key] + half


def _below(rows: dict[str, dict], key: str, chain: list[str]) -> tuple[bool, list[str]]:
    """Whether the means of ``chain`` increase, and the adjacent pairs whose 95% intervals overlap."""
    means = [rows[m][key] for m in chain]
    overlap = [
        f"{rows[a]['paper_name']}/{rows[b]['paper_name']}"
        for a, b in zip(chain, chain[1:], strict=False)
        if _interval(rows[a], key)[1] >= _interval(rows[b], key)[0]
    ]
    return all(x < y for x, y in zip(means, means[1:], strict=False)), overlap


def _verdict(holds: bool, overlap: list[str]) -> str:
    if not holds:
        return "does not hold"
    if not overlap:
        return "holds, every 95% interval apart"
    return f"holds on the means only: the 95% intervals of {', '.join(overlap)} overlap"


def orderings(rows: list[dict]) -> list[str]:
    """The paper's claims, each checked on our means and on our 95% intervals over seeds.

    A claim "holds, every 95% interval apart" when it holds on the means and no two intervals it
    compares overlap; "holds on the means only" names the pairs whose intervals overlap (with a few
    seeds the difference is not resolved); otherwise it "does not hold" (with the lowest height error
    or the measured survival).
    """
    by = {r["method"]: r for r in rows}
    names = {m: by[m]["paper_name"] for m in TABLE_METHODS}
    vel = _below(by, "lin_vel_error_m_s", ["vmts_student", "pie", "ts_student", "blind"])
    best = min(TABLE_METHODS, key=lambda m: by[m]["base_height_error_m"])
    if best == "vmts_student":
        overlap = [
            f"Ours/{names[m]}" for m in TABLE_METHODS if m != best and _below(by, "base_height_error_m", [best, m])[1]
        ]
        height = _verdict(True, overlap)
    else:
        height = f"does not hold (lowest: {names[best]})"
    ours = by["vmts_student"]
    goal = 0.885 * ours["duration_s"]
    low, high = _interval(ours, "survival_time_s")
    if ours["survival_time_s"] < goal:
        survival = f"does not hold ({ours['survival_time_s']:.1f} s, 95% interval up to {high:.1f} s)"
    else:
        survival = "holds, " + ("its 95% interval above the goal" if low >= goal else "on the mean only")
    return [
        f"velocity error Ours < PIE < TS < Blind: {_verdict(*vel)}",
        f"Ours has the lowest height error: {height}",
        f"Ours survives >= 88.5% of the run ({goal:.1f} s of {ours['duration_s']:.0f} s): {survival}",
    ]


def table_markdown(rows: list[dict]) -> str:
    """The table as markdown: ours (mean ± 95% CI over seeds) beside the paper's."""
    head = "| method | " + " | ".join(f"{label} ours | paper" for _, label in METRICS) + " | on terrain |"
    lines = [head, "|---" * (2 * len(METRICS) + 2) + "|"]
    for r in rows:
        cells = []
        for (key, _), digits in zip(METRICS, (3, 3, 1), strict=True):
            theirs = r[f"paper_{key}"]
            cells += [_cell(r[key], r[f"{key}_ci95"], digits), "" if theirs is None else f"{theirs:.{digits}f}"]
        frac = r["on_terrain_fraction"]
        lines.append(f"| {r['paper_name']} | " + " | ".join(cells) + f" | {'' if frac is None else f'{frac:.3f}'} |")
    return "\n".join(lines) + "\n"


def per_terrain_markdown(root: Path) -> str:
    """Survival (s) per terrain type of every table method: mean ± 95% CI over the seeds, robots per type."""
    evals = {m: json.loads((root / "eval" / f"{m}.json").read_text()) for m in TABLE_METHODS}
    types = list(evals[TABLE_METHODS[0]]["policy"].get("per_terrain_type", {}))
    head = "| terrain (robots) | " + " | ".join(PAPER_TABLE[m][0] for m in TABLE_METHODS) + " |"
    lines = [head, "|---" * (len(TABLE_METHODS) + 1) + "|"]
    for t in types:
        n = evals[TABLE_METHODS[0]]["policy"]["per_terrain_type"][t]["num_robots"]
        cells = []
        for m in TABLE_METHODS:
            mean = evals[m]["policy"]["per_terrain_type"][t]["survival_time_s"]
            ci = evals[m].get("policy_ci95", {}).get("per_terrain_type", {}).get(t, {}).get("survival_time_s")
            cells.append(_cell(mean, ci, 1))
        lines.append(f"| {t} ({n}) | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


TEACHER_NAMES = {"vmts_teacher": "VMTS teacher (MoE)", "ts_teacher": "TS teacher"}


def teachers_markdown(root: Path) -> str:
    """The teachers under the protocol, each on its students' worlds, and each student's share of its teacher.

    Not rows of the paper's table: what the students are measured against. A share is the mean over
    seeds of the student's survival over its teacher's on the same worlds (paired by seed) ± its 95%
    half-width, or the ratio of the means where the worlds differ.
    """
    evals = {m: json.loads((root / "eval" / f"{m}.json").read_text()) for m in (*TABLE_METHODS, *TEACHER_WORLDS)}
    lines = [
        "| teacher (on the worlds of) | " + " | ".join(label for _, label in METRICS) + " |",
        "|---" * (len(METRICS) + 1) + "|",
    ]
    for t, worlds in TEACHER_WORLDS.items():
        ev = evals[t]
        cells = [
            _cell(ev["policy"][key], ev.get("policy_ci95", {}).get(key), digits)
            for (key, _), digits in zip(METRICS, (3, 3, 1), strict=True)
        ]
        lines.append(f"| {TEACHER_NAMES[t]} ({PAPER_TABLE[worlds][0]}) | " + " | ".join(cells) + " |")
    lines += ["", "| student | its teacher | survival as a share of its teacher's |", "|---|---|---|"]
    for student, teacher in TEACHER_OF.items():
        share, half, paired = paired_share(evals[student], evals[teacher])
        cell = f"{100 * share:.1f}" + (f" ± {100 * half:.1f}%" if half is not None else "%")
        cell += " (paired by seed)" if paired else " (ratio of the means: other worlds)"
        lines.append(f"| {PAPER_TABLE[student][0]} | {TEACHER_NAMES[teacher]} | {cell} |")
    return "\n".join(lines) + "\n"


def plot_runs(root: Path, state: dict, out: Path) -> Path:
    """Mean reward and terrain level against iterations for every training run (teachers dashed)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    for name in sorted(s.removeprefix("train:") for s in state["stages"] if s.startswith("train:")):
        m = read_metrics(root / "runs" / name)
        style = "--" if name.endswith("_teacher") else "-"
        axes[0].plot(m["iteration"], m["mean_reward"], style, label=name)
        axes[1].plot(m["iteration"], m.get("Curriculum/terrain_level", [math.nan] * len(m["iteration"])), style)
    for ax, title in zip(axes, ("mean episode return", "terrain level (mean)"), strict=True):
        ax.set_xlabel("iteration of the run")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    return save_figure(fig, out)


def plot_barlow_level(root: Path, out: Path) -> Path:
    """The paper's Barlow Twins ablation: terrain level of TS, TS + BT (w/o MoE) and Ours during distillation."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, label in (("ts_student", "TS"), ("vmts_student_no_moe", "TS + Barlow Twins"), ("vmts_student", "Ours")):
        m = read_metrics(root / "runs" / name)
        ax.plot(m["iteration"], m.get("Curriculum/terrain_level", [math.nan] * len(m["iteration"])), label=label)
    ax.set_xlabel("distillation iteration")
    ax.set_ylabel("terrain level (mean)")
    ax.grid(alpha=0.3)
    ax.legend()
    return save_figure(fig, out)


PIE_ESTIMATES = (
    ("velocity", "velocity_m_s", "base velocity (m/s)"),
    ("clearance", "clearance_m", "foot clearance (m)"),
    ("height_map", "height_map_m", "height map (m)"),
)
"""PIE's regressions: training-loss term, key of ``pie_estimators.json``, title."""


def plot_pie_estimators(m: dict[str, list[float]], est: dict, scales: dict[str, float], out: Path) -> Path:
    """PIE's estimator RMSE during training (from its MSE terms, in physical units) beside the held-out RMSE.

    Args:
        m: PIE's run metrics (``loss/pie_<term>``: MSE in the targets' units).
        est: :func:`~vmts.evaluation.estimators.estimator_accuracy` of its final checkpoint.
        scales: Target units per physical unit of each term (velocity: the obs scale; clearance:
            ``FOOT_CLEARANCE_SCALE``; height map: 1).
    """
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, (term, key, title) in zip(axes, PIE_ESTIMATES, strict=True):
        mse = m.get(f"loss/pie_{term}", [math.nan] * len(m["iteration"]))
        ax.plot(m["iteration"], [math.sqrt(v) / scales[term] if v >= 0 else math.nan for v in mse], label="training")
        ax.plot([est["iteration"]], [est[f"{key}_rmse"]], "o", color="C3", label="held-out rollout")
        ax.axhline(est[f"{key}_zero_estimate_rmse"], ls="--", color="0.5", label="zero estimate (held out)")
        ax.set_title(title)
        ax.set_xlabel("iteration")
        ax.set_ylabel("RMSE")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    return save_figure(fig, out)


def write_report(root: Path, state: dict, p: ReproducePreset) -> dict:
    """Write the table, figures and report; returns their paths."""
    from vmts.envs.observations import FOOT_CLEARANCE_SCALE
    from vmts.evaluation.depth_video import DepthVideoCfg, record_depth
    from vmts.evaluation.estimators import estimator_accuracy
    from vmts.training.checkpoint import load_train_cfg

    rows = table_rows(root)
    md = table_markdown(rows)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(root / "table.md", md)
    atomic_write_text(root / "table.csv", buf.getvalue())
    atomic_write_text(root / "table.json", json.dumps(rows, indent=2) + "\n")
    terrain_md = per_terrain_markdown(root)
    atomic_write_text(root / "per_terrain.md", terrain_md)
    teachers_md = teachers_markdown(root)
    atomic_write_text(root / "teachers.md", teachers_md)
    courses = {m: state["stages"][f"sim2sim:{m}"]["outputs"]["summaries"] for m in TABLE_METHODS}
    courses_md = sim2sim_table(courses)
    atomic_write_text(root / "sim2sim.md", courses_md)
    fig = root / "figures"
    curves = plot_runs(root, state, fig / "curves.png")
    barlow = plot_barlow_level(root, fig / "barlow_level.png")
    teacher_run = root / "runs" / "vmts_teacher"
    title = "VMTS teacher: mean gate weight per terrain type"
    gates = plot_gates(read_metrics(teacher_run), fig / "gates.png", 0.1, title)
    student = state["stages"]["train:vmts_student"]["outputs"]["checkpoint"]
    strip_cfg = DepthVideoCfg(
        checkpoint=student, terrain_type="stairs_up", level=1 if p.tiny else 4, output=str(fig / "depth.mp4")
    )
    depth = [q for q in record_depth(strip_cfg) if q.suffix == ".png"][0]
    pie = state["stages"]["train:pie"]["outputs"]["checkpoint"]
    est = estimator_accuracy(
        pie, num_envs=p.eval_num_envs or 64, duration_s=p.eval_duration_s or 10.0, level=1 if p.tiny else 3
    )
    atomic_write_text(root / "pie_estimators.json", json.dumps(est, indent=2) + "\n")
    pie_cfg, _ = load_train_cfg(pie)
    scales = {"velocity": pie_cfg.env.obs_scales.lin_vel, "clearance": FOOT_CLEARANCE_SCALE, "height_map": 1.0}
    pie_fig = plot_pie_estimators(read_metrics(root / "runs" / "pie"), est, scales, fig / "pie_estimators.png")
    est_line = ", ".join(
        f"{label} {est[f'{k}_rmse']:.3f} (zero estimate {est[f'{k}_zero_estimate_rmse']:.3f})"
        for k, label in (
            ("velocity_m_s", "velocity (m/s)"),
            ("clearance_m", "clearance (m)"),
            ("height_map_m", "height map (m)"),
        )
    )
    wall_s = {k: stage_wall_s(root, k, v) for k, v in state["stages"].items()}
    walls = "\n".join(f"| {k} | {w / 60:.1f} |" for k, w in wall_s.items())
    total_h = sum(wall_s.values()) / 3600
    gpu_h = paper_gpu_training_s(stages(REPRODUCE_PRESETS["gpu"])) / 3600
    report = f"""# VMTS reproduction: preset `{p.name}`, N = {state["iterations"]}

Reproduce: `vmts reproduce --preset {p.name} --results {root}` (resumable: run it again to go on).
Budgets: teachers and students N = {state["iterations"]} iterations each, Blind and PIE 2N; the
teachers and Blind with {p.rl_envs} robots, the students and PIE with {p.camera_envs} (a depth image per
robot). Evaluation: `vmts eval --protocol paper` (see `vmts.evaluation.protocol`), every method with
its own inputs (students and PIE with their camera and history); mean ± 95% confidence interval
over seeds.

## Table

{md}
{chr(10).join(f"- {c}" for c in orderings(rows))}

Survival per terrain type (s of {rows[0]["duration_s"]:g}; `per_terrain.md`):

{terrain_md}
## The teachers

What the students distil, under the same protocol: each teacher on the robots per terrain type of
its students (`vmts eval --robots-from`), so that a student's survival is a share of its teacher's
on the same worlds (`teachers.md`).

{teachers_md}
## On the sim2sim courses

Each method exported (`vmts export`) and walked over `vmts sim2sim --course {p.sim2sim_course}` in plain
MuJoCo, {p.sim2sim_trials} trial(s) per course (trial 0 from the nominal start, the others perturbed),
depth from MuJoCo's ray casting, under training's servos and explicit PD torques at 1 kHz
(`sim2sim.md`; the runs' JSONs in `sim2sim/<method>/`). A cell: the trials in which each obstacle
was crossed, up then down, and the falls.

{courses_md}

PIE's estimators on a held-out rollout (`pie_estimators.json`, RMSE against the simulator's truth): {est_line}.

![PIE's estimators](figures/pie_estimators.png)

## Figures

![reward and terrain level](figures/curves.png)

![Barlow Twins ablation](figures/barlow_level.png)

![gate by terrain type](figures/gates.png)

![VMTS student on stairs](figures/{depth.name})

## Stage wall times

Training stages: the run's own clock (``wall_s`` of its metrics.csv, summed over resumed sessions);
the others: the last call that ran them.

| stage | minutes |
|---|---|
{walls}

In all {total_h:.1f} h. The GPU preset (N = 4000, the paper's) has not been timed here; its trainings
at {PAPER_GPU.source} would take ~{gpu_h:.0f} h: a line, not a promise.
"""
    atomic_write_text(root / "report.md", report)
    return {
        "table": str(root / "table.md"),
        "per_terrain": str(root / "per_terrain.md"),
        "teachers": str(root / "teachers.md"),
        "sim2sim": str(root / "sim2sim.md"),
        "report": str(root / "report.md"),
        "figures": [str(q) for q in (curves, barlow, gates, depth, pie_fig)],
        "pie_estimators": str(root / "pie_estimators.json"),
    }
