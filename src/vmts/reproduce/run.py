"""``vmts reproduce``: run the stages of the paper's comparison, resumable stage by stage.

The results folder holds ``reproduce.json``: the preset and N it was made with, and for every
finished stage what it produced and from which inputs. A stage runs when it is not recorded as
finished, or when its inputs changed (a student whose teacher checkpoint is another one, an
evaluation of another checkpoint). A training stage that was cut (Ctrl-C, a signal, a crash)
goes on from its last checkpoint in ``runs/<method>/``; Ctrl-C during a training saves a
checkpoint first (the trainer's signal handling), and an evaluation that was cut is redone.
A training stage whose inputs changed starts its run over. Only the newest checkpoint of a run is
kept when it finishes or is stopped by a signal (the folder is meant to be committed, also between
the sessions of a long reproduction); after a crash every checkpoint stays.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from vmts.errors import ConfigError
from vmts.outputs import atomic_write_text, check_folder
from vmts.reproduce.budget import Progress, describe
from vmts.reproduce.plan import REPRODUCE_PRESETS, ReproducePreset, Stage, stages, train_cfg_for

STATE_FILE = "reproduce.json"
STAGE_INPUTS_FILE = "stage_inputs.json"
"""In each training run's folder: the inputs it was started from. A run whose inputs differ from the
stage's current ones (a student of a retrained teacher) is started over instead of resumed."""


@dataclass
class ReproduceCfg:
    """``vmts reproduce``: train and evaluate the paper's six methods with equal budgets, then write the report."""

    preset: str = "cpu"
    """cpu (2 cores, hours: resume across sessions), gpu (one CUDA GPU, the paper's N = 4000) or smoke (tests)."""
    results: str = "results/paper_v2"
    """Folder of the runs, evaluations, table, figures and report (one preset and N per folder;
    ``results/paper`` holds the first CPU reproduction, N = 1000 under the earlier recipe)."""
    iterations: int | None = None
    """N, iterations per phase (default: the preset's; single-phase methods get 2N)."""
    dry_run: bool = False
    """Print each stage (finished or not, its budget and robots, its wall time as measured runs of it
    took; what it took itself once it has run, how far a cut training got) and the wall time left,
    and run nothing."""


class StageInterruptedError(RuntimeError):
    """A stage stopped early (a signal); its progress is saved and the next call goes on."""

    def __init__(self, stage: str, signum: int) -> None:
        super().__init__(f"stage {stage} stopped by signal {signum}; run the same command again to go on")
        self.signum = signum


def resolve(cfg: ReproduceCfg) -> tuple[ReproducePreset, int, Path]:
    """The preset, N and results folder of a call, checked against what the folder was made with.

    Raises:
        ConfigError: an unknown preset, N < 1, or a results folder made by another preset or N.
    """
    if cfg.preset not in REPRODUCE_PRESETS:
        raise ConfigError(f"unknown --preset {cfg.preset!r}; expected one of {sorted(REPRODUCE_PRESETS)}")
    p = REPRODUCE_PRESETS[cfg.preset]
    n = p.iterations if cfg.iterations is None else cfg.iterations
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"--iterations (N, the budget of each phase) must be an integer >= 1, got {n!r}")
    root = check_folder(cfg.results, "--results")
    state = read_state(root)
    if state and (state["preset"], state["iterations"]) != (p.name, n):
        raise ConfigError(
            f"results folder {str(root)!r} holds a reproduction with --preset {state['preset']} and N = "
            f"{state['iterations']}, not --preset {p.name} and N = {n}; use another --results folder"
        )
    return p, n, root


def read_state(root: Path) -> dict:
    """The folder's ``reproduce.json`` ({} when there is none)."""
    path = root / STATE_FILE
    if not path.is_file():
        return {}
    try:
        state = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{str(path)!r} is not valid JSON ({exc.msg}); repair or remove it") from exc
    if not isinstance(state, dict) or not {"preset", "iterations", "stages"} <= set(state):
        raise ConfigError(f"{str(path)!r} is not a reproduce.json (expected keys preset, iterations, stages)")
    return state


def reproduce(cfg: ReproduceCfg) -> dict:
    """Run every unfinished stage in order; returns the final state.

    Raises:
        StageInterruptedError: a training stage was stopped by a signal (progress saved).
    """
    p, n, root = resolve(cfg)
    state = read_state(root) or {"preset": p.name, "iterations": n, "stages": {}}
    plan = stages(p, n)
    if cfg.dry_run:
        done = {s.name for s in plan if state["stages"].get(s.name, {}).get("inputs") == _inputs(s, state, root)}
        print("\n".join(describe(plan, done, p, _progress(plan, state, root, done))))
        return state
    for s in plan:
        inputs = _inputs(s, state, root)
        record = state["stages"].get(s.name)
        if record is not None and record["inputs"] == inputs:
            continue
        print(f"[reproduce] {s.name}", flush=True)
        start = time.time()
        outputs = _run_stage(s, p, state, root, inputs)
        state["stages"][s.name] = {"inputs": inputs, "outputs": outputs, "wall_s": round(time.time() - start, 1)}
        root.mkdir(parents=True, exist_ok=True)
        atomic_write_text(root / STATE_FILE, json.dumps(state, indent=2) + "\n")
    return state


def _progress(plan: list[Stage], state: dict, root: Path, done: set[str]) -> dict[str, Progress]:
    """What the stages that have run took, for the dry run.

    Each finished stage (a training on its run's own clock) and each training cut part-way (its
    newest checkpoint, and its clock up to that iteration; not one that would start over).
    """
    from vmts.evaluation.curves import read_metrics
    from vmts.reproduce.report import stage_wall_s

    out: dict[str, Progress] = {}
    for s in plan:
        if s.name in done:
            out[s.name] = Progress(stage_wall_s(root, s.name, state["stages"][s.name]), s.iterations or None)
            continue
        run = root / "runs" / s.method
        last = _resumable(run, _inputs(s, state, root)) if s.name.startswith("train:") else None
        if last is None:  # not started, or it would start over
            continue
        iterations = _iteration(last)
        try:
            metrics = read_metrics(run)
        except ConfigError:  # no metrics (pruned): nothing to time it by
            continue
        clock = [w for i, w in zip(metrics["iteration"], metrics["wall_s"], strict=True) if i <= iterations]
        if clock:
            out[s.name] = Progress(clock[-1], iterations)
    return out


def _inputs(s: Stage, state: dict, root: Path) -> dict:
    """What a stage's result depends on: its budget, and the recorded outputs of the stages it reads."""
    done = state["stages"]
    if s.name.startswith("train:"):
        inputs: dict = {"iterations": s.iterations}
        if s.teacher:
            inputs["teacher"] = done.get(f"train:{s.teacher}", {}).get("outputs")
        return inputs
    if s.name.startswith(("eval:", "sim2sim:")):
        inputs = {"trained": done.get(f"train:{s.method}", {}).get("outputs")}
        if s.robots_from:
            inputs["robots_from"] = done.get(f"train:{s.robots_from}", {}).get("outputs")
        return inputs
    return {k: v.get("outputs") for k, v in sorted(done.items()) if k != "report"}


def _run_stage(s: Stage, p: ReproducePreset, state: dict, root: Path, inputs: dict) -> dict:
    if s.name.startswith("train:"):
        return _train(s, p, state, root, inputs)
    if s.name.startswith("eval:"):
        return _evaluate(s, p, state, root)
    if s.name.startswith("sim2sim:"):
        return walk_courses(s, p, state, root)
    from vmts.reproduce.report import write_report

    return write_report(root, state, p)


def _train(s: Stage, p: ReproducePreset, state: dict, root: Path, inputs: dict) -> dict:
    from vmts.training.checkpoint import load_train_cfg
    from vmts.training.runner import Trainer

    run = root / "runs" / s.method
    last = _resumable(run, inputs)
    run.mkdir(parents=True, exist_ok=True)
    if last is not None:  # a cut run goes on from its last checkpoint
        cfg, _ = load_train_cfg(last)
        cfg.resume, cfg.max_iterations = str(last), s.iterations
    else:  # a fresh run: nothing stays of a stale run or of one cut before its first checkpoint
        for leftover in run.glob("*"):
            if leftover.is_file():
                leftover.unlink()
        teacher = state["stages"][f"train:{s.teacher}"]["outputs"]["checkpoint"] if s.teacher else ""
        cfg = train_cfg_for(s, p, teacher)
    atomic_write_text(run / STAGE_INPUTS_FILE, json.dumps(inputs, indent=2) + "\n")
    trainer = Trainer(cfg, run_dir=run)
    try:
        path = trainer.learn()
    finally:
        trainer.close()
    _keep_newest(run)  # a cut run keeps the checkpoint it goes on from; a finished one its final checkpoint
    if trainer.stop_signal is not None:
        raise StageInterruptedError(s.name, int(trainer.stop_signal))
    return {"checkpoint": str(path), "sha256": _sha256(path), "run": str(run)}


def _keep_newest(run: Path) -> None:
    """Delete every checkpoint of ``run`` but the newest (the folder is committed between sessions)."""
    newest = _newest(run)
    for old in run.glob("model_*.pt"):
        if old != newest:
            old.unlink()


def _sha256(path: Path) -> str:
    """Content hash of a file: a redone stage's outputs differ from the old ones even under the same name."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _iteration(ckpt: Path) -> int:
    """The iteration of checkpoint ``model_<N>.pt``."""
    return int(ckpt.stem.split("_")[1])


def _newest(run: Path) -> Path | None:
    ckpts = sorted(run.glob("model_*.pt"), key=_iteration) if run.is_dir() else []
    return ckpts[-1] if ckpts else None


def _resumable(run: Path, inputs: dict) -> Path | None:
    """The checkpoint a training stage of ``inputs`` goes on from (None: it starts afresh).

    The run's newest checkpoint, unless the run was started from other inputs (e.g. an older
    teacher) and so starts over. ``_train`` and the dry run both ask this.
    """
    made_from = run / STAGE_INPUTS_FILE
    if made_from.is_file() and json.loads(made_from.read_text()) != inputs:
        return None
    return _newest(run)


def _evaluate(s: Stage, p: ReproducePreset, state: dict, root: Path) -> dict:
    from vmts.evaluation.evaluate import EvalCfg, evaluate

    ckpt = state["stages"][f"train:{s.method}"]["outputs"]["checkpoint"]
    worlds = state["stages"][f"train:{s.robots_from}"]["outputs"]["checkpoint"] if s.robots_from else ""
    cfg = EvalCfg(
        checkpoint=ckpt,
        protocol="paper",
        num_envs=p.eval_num_envs,
        duration_s=p.eval_duration_s,
        num_seeds=p.eval_num_seeds,
        zero_action_baseline=s.method == "blind",  # one zero-action reference for the table
        robots_from=worlds,  # a teacher: on its students' robots per terrain type
    )
    out = root / "eval" / f"{s.method}.json"
    atomic_write_text(out, json.dumps(evaluate(cfg), indent=2) + "\n")
    return {"eval": str(out)}


def walk_courses(s: Stage, p: ReproducePreset, state: dict, root: Path) -> dict:
    """Export the method's checkpoint and walk it over the preset's courses under both actuator models."""
    from vmts.deploy.export import ExportCfg, export_policy
    from vmts.deploy.sim2sim import ACTUATORS, Sim2SimCfg, sim2sim

    ckpt = state["stages"][f"train:{s.method}"]["outputs"]["checkpoint"]
    out = root / "sim2sim" / s.method
    export = out / "export"
    export_policy(ExportCfg(checkpoint=ckpt, output=str(export)))
    summaries = {}
    for actuator in ACTUATORS:
        cfg = Sim2SimCfg(
            policy=str(export),
            course=p.sim2sim_course,
            actuator=actuator,
            depth="raycast",
            output=str(out),
            video=False,
            duration_s=p.sim2sim_duration_s,
            trials=p.sim2sim_trials,
        )
        sim2sim(cfg)
        summaries[actuator] = str(out / f"summary_{actuator}.json")
    return {"summaries": summaries, "export": str(export)}


def run_reproduce_cli(cfg: ReproduceCfg) -> int:
    """``vmts reproduce``: exit 0 when every stage is done, 128 + signal when a stage was stopped."""
    try:
        state = reproduce(cfg)
    except StageInterruptedError as exc:
        print(f"[reproduce] {exc}")
        return 128 + exc.signum
    if not cfg.dry_run:
        print(f"[reproduce] all {len(state['stages'])} stages done: {Path(cfg.results) / 'report.md'}")
    print(json.dumps(asdict(cfg)))
    return 0
