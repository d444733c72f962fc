"""``vmts reproduce``: every stage runs once, an interrupted stage goes on, finished stages are skipped, bad input."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

from vmts.cli import main
from vmts.reproduce.plan import REPRODUCE_PRESETS, TABLE_METHODS, stages
from vmts.reproduce.report import orderings, stage_wall_s
from vmts.training.runner import Trainer


def test_budgets_follow_the_paper():
    plan = {s.name: s for s in stages(REPRODUCE_PRESETS["cpu"], 10)}
    assert plan["train:vmts_teacher"].iterations == plan["train:ts_teacher"].iterations == 10
    assert plan["train:blind"].iterations == plan["train:pie"].iterations == 20  # single-phase: 2N
    assert plan["train:vmts_student_no_moe"].teacher == "ts_teacher" and plan["train:vmts_student"].teacher == (
        "vmts_teacher"
    )
    evals = [s for s in plan.values() if s.name.startswith("eval:")]
    assert [s.method for s in evals] == [*TABLE_METHODS, "vmts_teacher", "ts_teacher"]
    assert [s.robots_from for s in evals[-2:]] == ["vmts_student", "ts_student"]  # on their students' worlds
    assert list(plan)[-1] == "report"


def _files(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) for p in root.rglob("*") if p.is_file()}


@pytest.mark.slow  # about 20 s: four tiny trainings and a cut one
def test_interrupted_stage_goes_on_and_finished_stages_are_skipped(tmp_path, monkeypatch, capsys):
    results = tmp_path / "paper"
    argv = ["reproduce", "--preset", "smoke", "--iterations", "2", "--results", str(results)]
    original = Trainer._log

    def stop_the_last_student(self, *args, **kwargs):
        original(self, *args, **kwargs)
        if self.run_dir.name == "ts_student":
            self.stop_signal = signal.SIGINT  # as Ctrl-C after the first iteration

    monkeypatch.setattr(Trainer, "_log", stop_the_last_student)
    assert main(argv) == 128 + signal.SIGINT
    state = json.loads((results / "reproduce.json").read_text())
    assert "train:vmts_student_no_moe" in state["stages"] and "train:ts_student" not in state["stages"]
    assert [p.name for p in (results / "runs" / "ts_student").glob("model_*.pt")] == ["model_1.pt"]
    teacher_files = _files(results / "runs" / "ts_teacher")

    monkeypatch.setattr(Trainer, "_log", original)
    capsys.readouterr()
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "[reproduce] train:ts_student" in out and "[reproduce] train:ts_teacher" not in out
    assert _files(results / "runs" / "ts_teacher") == teacher_files  # a finished stage is never re-run
    state = json.loads((results / "reproduce.json").read_text())
    assert len(state["stages"]) == len(stages(REPRODUCE_PRESETS["smoke"], 2))
    assert [p.name for p in (results / "runs" / "ts_student").glob("model_*.pt")] == ["model_2.pt"]
    metrics = (results / "runs" / "ts_student" / "metrics.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in metrics[1:]] == ["1", "2"]  # went on from iteration 1

    table = (results / "table.md").read_text()
    for name in ("Blind", "PIE", "TS", "Ours", "Ours w/o Barlow", "Ours w/o MoE", "(zero action)"):
        assert f"| {name} |" in table
    report = (results / "report.md").read_text()
    assert (results / "pie_estimators.json").is_file() and "PIE's estimators" in report
    assert "would take ~108 h: a line, not a promise" in report  # the GPU preset at the paper's rates
    courses = (results / "sim2sim.md").read_text()
    assert all(f"| {name} | {a} | walks" in courses for name in ("Blind", "PIE", "Ours") for a in ("servo", "pd_1khz"))
    assert "| stairs_up (" in (results / "per_terrain.md").read_text() and courses in report
    teachers = (results / "teachers.md").read_text()
    assert teachers in report and "| VMTS teacher (MoE) (Ours) |" in teachers
    teacher_eval = json.loads((results / "eval" / "ts_teacher.json").read_text())
    assert teacher_eval["robots_from"] == state["stages"]["train:ts_student"]["outputs"]["checkpoint"]
    assert "| Ours w/o MoE | TS teacher | " in teachers and "(paired by seed)" in teachers
    for fig in ("curves.png", "barlow_level.png", "gates.png", "depth_strip.png", "pie_estimators.png"):
        assert (results / "figures" / fig).is_file() and fig in report
    rows = json.loads((results / "table.json").read_text())
    assert len(orderings(rows)) == 3 and all(r["seeds"] == 1 for r in rows)

    before = _files(results)
    capsys.readouterr()
    assert main(argv) == 0
    ran = [line for line in capsys.readouterr().out.splitlines() if line.startswith("[reproduce] ")]
    assert len(ran) == 1 and "stages done" in ran[0]  # nothing ran
    assert _files(results) == before


def test_a_cut_or_finished_run_keeps_only_its_newest_checkpoint(tmp_path):
    from vmts.reproduce.run import _keep_newest

    for it in (50, 100, 950, 1000):  # numeric order, not the names' (model_950 > model_1000 as text)
        (tmp_path / f"model_{it}.pt").write_bytes(b"x")
    (tmp_path / "metrics.csv").write_text("iteration\n")
    _keep_newest(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.csv", "model_1000.pt"]


def test_a_run_of_other_inputs_starts_over_and_one_of_the_same_inputs_goes_on(tmp_path, monkeypatch):
    from vmts.reproduce import run as rr
    from vmts.reproduce.plan import Stage
    from vmts.training.config import preset

    seen: list[str] = []

    class FakeTrainer:  # records where it starts from, "trains" by writing the final checkpoint
        def __init__(self, cfg, run_dir) -> None:
            seen.append(cfg.resume)
            self.run_dir, self.stop_signal = Path(run_dir), None

        def learn(self) -> Path:
            (self.run_dir / "model_2.pt").write_text("trained")
            return self.run_dir / "model_2.pt"

        def close(self) -> None:
            pass

    monkeypatch.setattr("vmts.training.runner.Trainer", FakeTrainer)
    monkeypatch.setattr("vmts.training.checkpoint.load_train_cfg", lambda path: (preset("smoke"), {}))
    monkeypatch.setattr(rr, "train_cfg_for", lambda s, p, teacher: preset("smoke"))
    stage = Stage("train:ts_student", "ts_student", 2, "ts_teacher")
    state = {"stages": {"train:ts_teacher": {"outputs": {"checkpoint": "teacher.pt"}}}}
    run = tmp_path / "runs" / "ts_student"
    run.mkdir(parents=True)
    (run / "model_1.pt").write_text("of the old teacher")
    (run / rr.STAGE_INPUTS_FILE).write_text(json.dumps({"iterations": 2, "teacher": {"sha256": "old"}}))
    new = {"iterations": 2, "teacher": {"sha256": "new"}}
    rr._train(stage, REPRODUCE_PRESETS["smoke"], state, tmp_path, new)
    assert seen == [""]  # started over, not resumed from the old teacher's student
    assert json.loads((run / rr.STAGE_INPUTS_FILE).read_text()) == new
    rr._train(stage, REPRODUCE_PRESETS["smoke"], state, tmp_path, new)
    assert seen == ["", str(run / "model_2.pt")]  # same inputs: goes on from its checkpoint


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--preset", "laptop"], ["'laptop'", "cpu", "gpu"]),
        (["--preset", "smoke", "--iterations", "0"], ["--iterations", "got 0"]),
    ],
)
def test_bad_input(tmp_path, capsys, argv, words):
    assert main(["reproduce", "--results", str(tmp_path / "r"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(w in err for w in words)
    assert not (tmp_path / "r").exists()


def test_a_results_folder_of_another_preset_is_refused(tmp_path, capsys):
    root = tmp_path / "r"
    root.mkdir()
    (root / "reproduce.json").write_text(json.dumps({"preset": "gpu", "iterations": 4000, "stages": {}}))
    assert main(["reproduce", "--preset", "smoke", "--results", str(root)]) == 2
    err = capsys.readouterr().err
    assert "--preset gpu and N = 4000" in err and "--preset smoke and N = 1" in err


def test_stage_wall_time_of_a_resumed_training_is_its_whole_clock(tmp_path):
    # reproduce.json times only the last call (a resumed training: 60 s); the run's metrics.csv keeps its clock
    run = tmp_path / "runs" / "pie"
    run.mkdir(parents=True)
    (run / "metrics.csv").write_text("iteration,wall_s\n1,5.0\n2,9000.0\n3,9060.0\n")
    assert stage_wall_s(tmp_path, "train:pie", {"wall_s": 60.0}) == 9060.0
    assert stage_wall_s(tmp_path, "train:blind", {"wall_s": 42.0}) == 42.0  # no run folder: the record
    assert stage_wall_s(tmp_path, "eval:pie", {"wall_s": 7.5}) == 7.5


def _rows(vel: dict[str, tuple[float, float]], height: dict[str, float], survival: tuple[float, float]) -> list[dict]:
    """Table rows of the six methods: velocity error (mean, 95% half-width), height error, Ours' survival."""
    names = {"vmts_student": "Ours", "pie": "PIE", "ts_student": "TS", "blind": "Blind"}
    rows = []
    for m in TABLE_METHODS:
        v, v_ci = vel.get(m, (0.5, 0.01))
        s, s_ci = survival if m == "vmts_student" else (50.0, 1.0)
        rows.append({
            "method": m, "paper_name": names.get(m, m), "duration_s": 100.0,
            "lin_vel_error_m_s": v, "lin_vel_error_m_s_ci95": v_ci,
            "base_height_error_m": height.get(m, 0.05), "base_height_error_m_ci95": 0.002,
            "survival_time_s": s, "survival_time_s_ci95": s_ci,
        })  # fmt: skip
    return rows


def test_orderings_judge_the_paper_claims_on_means_and_on_intervals():
    apart = {"vmts_student": (0.2, 0.01), "pie": (0.3, 0.01), "ts_student": (0.4, 0.01), "blind": (0.5, 0.01)}
    vel, height, survival = orderings(_rows(apart, {"vmts_student": 0.03}, (95.0, 2.0)))
    assert vel.endswith(": holds, every 95% interval apart")
    assert height.endswith(": holds, every 95% interval apart")  # 0.03 + 0.002 < 0.05 - 0.002
    assert survival == "Ours survives >= 88.5% of the run (88.5 s of 100 s): holds, its 95% interval above the goal"

    close = dict(apart, pie=(0.25, 0.04))  # PIE's interval [0.21, 0.29] reaches Ours' [0.19, 0.21]
    vel, height, survival = orderings(_rows(close, {"vmts_student": 0.049}, (89.0, 1.0)))
    assert vel.endswith(": holds on the means only: the 95% intervals of Ours/PIE overlap")
    assert "holds on the means only" in height and "Ours/PIE" in height  # 0.049 vs 0.05, each ± 0.002
    assert survival.endswith(": holds, on the mean only")  # 89 - 1 < 88.5

    swapped = dict(apart, blind=(0.1, 0.01))
    vel, height, survival = orderings(_rows(swapped, {"blind": 0.01}, (37.3, 3.0)))
    assert vel.endswith(": does not hold") and height.endswith(": does not hold (lowest: Blind)")
    assert survival.endswith(": does not hold (37.3 s, 95% interval up to 40.3 s)")


def test_the_dry_run_states_each_budget_and_its_measured_wall_time():
    from vmts.reproduce.budget import CPU_COSTS, describe

    cpu = REPRODUCE_PRESETS["cpu"]
    plan = stages(cpu, 100)
    lines = describe(plan, {"train:vmts_teacher"}, cpu)
    by_stage = {line.split()[1]: line for line in lines[: len(plan)]}
    assert by_stage["train:vmts_teacher"].startswith("done") and by_stage["train:blind"].startswith("todo")
    assert "200 iterations of 1024 robots" in by_stage["train:blind"]
    assert "100 iterations of 256 robots, from the ts_teacher stage's checkpoint" in by_stage["train:ts_student"]
    teacher = CPU_COSTS["train:vmts_teacher"]
    assert f"~{teacher.low_s * 100 / 60:.0f} min" in by_stage["train:vmts_teacher"]
    measured = [s for s in plan if s.name in CPU_COSTS]
    low = sum(CPU_COSTS[s.name].low_s * (s.iterations or 1) for s in measured)
    high = sum(CPU_COSTS[s.name].high_s * (s.iterations or 1) for s in measured)
    left_low = low - teacher.low_s * 100
    total = next(line for line in lines if line.startswith("wall time left"))
    assert f"~{left_low / 60:.0f}-" in total and f"all stages: ~{low / 60:.0f}-{high / 60:.0f} min" in total
    assert any(CPU_COSTS["train:blind"].source in line for line in lines)  # where each figure comes from


def test_a_preset_never_measured_says_so_instead_of_guessing():
    from vmts.reproduce.budget import describe

    gpu = REPRODUCE_PRESETS["gpu"]
    lines = describe(stages(gpu), set(), gpu)
    assert "4000 iterations of 4096 robots" in lines[0] and "time not measured" in lines[0]
    assert lines[-2] == "wall time: no stage of preset 'gpu' has been measured (no estimate)"
    # beside it, the paper's own GPU rates: 2.7 s/it without a camera, 14.4 s/it with one
    assert lines[0].endswith("(the paper's GPU: ~180 min (3.0 h))")  # 4000 x 2.7 s
    assert "eval:" in lines[8] and lines[8].endswith("time not measured")
    # teachers 3 + 3 h, Blind 2N: 6 h; PIE 2N and four students N at the camera rate: 32 + 4 x 16 h
    assert lines[-1].startswith("the paper's GPU: trainings ~6480 min (108.0 h) at its own rates")


def test_the_dry_run_times_what_has_run_and_counts_a_cut_training_at_its_own_rate(tmp_path):
    from vmts.reproduce import run as rr
    from vmts.reproduce.budget import CPU_COSTS, describe

    cpu = REPRODUCE_PRESETS["cpu"]
    plan = stages(cpu, 100)  # Blind and PIE: 200 iterations
    blind = {"inputs": {"iterations": 200}, "outputs": {}, "wall_s": 5.0}
    state = {"preset": "cpu", "iterations": 100, "stages": {"train:blind": blind}}
    for method, rows in (("blind", "1,10.0\n200,1800.0\n"), ("pie", "1,9.0\n50,400.0\n51,480.0\n")):
        run = tmp_path / "runs" / method
        run.mkdir(parents=True)
        (run / "metrics.csv").write_text("iteration,wall_s\n" + rows)
        (run / rr.STAGE_INPUTS_FILE).write_text(json.dumps({"iterations": 200}))
    (tmp_path / "runs" / "pie" / "model_50.pt").write_bytes(b"x")  # cut after 50 of 200 (metrics ran on to 51)
    progress = rr._progress(plan, state, tmp_path, {"train:blind"})
    assert set(progress) == {"train:blind", "train:pie"}
    assert (progress["train:blind"].wall_s, progress["train:pie"].wall_s) == (1800.0, 400.0)
    lines = describe(plan, {"train:blind"}, cpu, progress)
    by_stage = {line.split()[1]: line for line in lines[: len(plan)]}
    assert "; took 30 min; estimated ~" in by_stage["train:blind"]  # its run's clock, not the record's 5 s
    # PIE: 400 s for 50 iterations = 8 s/it, so its 150 iterations left take 20 min
    assert "50 done in 7 min, 8.00 s/it: ~20 min left at that rate" in by_stage["train:pie"]
    estimated = sum(CPU_COSTS[s.name].low_s * (s.iterations or 1) for s in plan if s.name in CPU_COSTS)
    estimated -= sum(CPU_COSTS[n].low_s * 200 for n in ("train:blind", "train:pie"))
    total = next(line for line in lines if line.startswith("wall time left"))
    assert total.startswith(f"wall time left: ~{(estimated + 1200) / 60:.0f}-")
    assert f"all stages: ~{(estimated + 1800 + 1600) / 60:.0f}-" in total


def test_the_totals_name_the_stages_never_measured(monkeypatch):
    from vmts.reproduce import budget

    cpu = REPRODUCE_PRESETS["cpu"]
    costs = {k: v for k, v in budget.CPU_COSTS.items() if k != "train:ts_teacher"}
    monkeypatch.setitem(budget.COSTS, "cpu", costs)
    lines = budget.describe(stages(cpu, 10), set(), cpu)
    assert lines[1].endswith("time not measured")
    total = next(line for line in lines if line.startswith("wall time left"))
    assert "without train:ts_teacher" in total and total.endswith("(not measured)")


def _run(course: str, crossed: list[bool], fell: bool) -> dict:
    labels = {"flat": [], "step_15cm": ["step up 15 cm", "step down 15 cm"]}[course]
    return {
        "course": course,
        "fell": fell,
        "obstacles": [{"label": a, "crossed": c} for a, c in zip(labels, crossed, strict=True)],
    }


def test_sim2sim_cells_count_each_obstacle_crossed_and_the_falls():
    from vmts.reproduce.sim2sim_table import course_cell

    step = [_run("step_15cm", [True, True], False), _run("step_15cm", [True, False], True)]
    step.append(_run("step_15cm", [False, False], True))
    assert course_cell(step) == "2/3, 1/3 (2 falls)"
    assert course_cell([_run("step_15cm", [True, True], False)] * 3) == "3/3, 3/3"
    assert course_cell([_run("flat", [], False), _run("flat", [], True)]) == "walks 1/2"


def test_sim2sim_table_has_a_row_per_method_and_actuator(tmp_path):
    from vmts.reproduce.sim2sim_table import sim2sim_table

    runs = {}
    for method, crossed in (("blind", [True, False]), ("vmts_student", [True, True])):
        for actuator in ("servo", "pd_1khz"):
            path = tmp_path / f"{method}_{actuator}.json"
            path.write_text(json.dumps([_run("flat", [], False), _run("step_15cm", crossed, not all(crossed))]))
            runs.setdefault(method, {})[actuator] = str(path)
    lines = sim2sim_table(runs).splitlines()
    assert lines[0] == "| method | actuator | flat | step_15cm |"
    assert lines[2] == "| Blind | servo | walks 1/1 | 1/1, 0/1 (1 fall) |"
    assert lines[5] == "| Ours | pd_1khz | walks 1/1 | 1/1, 1/1 |"


def test_the_sim2sim_stage_exports_and_walks_both_actuator_models(policy_exports, tmp_path):
    from vmts.reproduce.plan import Stage
    from vmts.reproduce.run import walk_courses

    ckpt, _ = policy_exports["vmts_student"]
    state = {"stages": {"train:vmts_student": {"outputs": {"checkpoint": str(ckpt)}}}}
    out = walk_courses(Stage("sim2sim:vmts_student", "vmts_student"), REPRODUCE_PRESETS["smoke"], state, tmp_path)
    assert (tmp_path / "sim2sim" / "vmts_student" / "export" / "policy.onnx").is_file()
    for actuator in ("servo", "pd_1khz"):
        (run,) = json.loads(Path(out["summaries"][actuator]).read_text())
        assert run["course"] == "flat" and run["actuator"] == actuator and run["duration_s"] == 0.2
