"""The ``vmts`` command line: training, evaluation, pictures, export, sim-to-sim and deployment.

Each subcommand's options are its config dataclass, parsed by tyro (``vmts train --help``
lists every field with its docstring). ``--preset`` picks the starting config of ``train``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import tyro

from vmts.errors import ConfigError


def _train(argv: list[str]) -> int:
    from vmts.training.checkpoint import load_train_cfg
    from vmts.training.config import PRESETS, TrainCfg, preset
    from vmts.training.runner import Trainer
    from vmts.training.students import student_train_cfg

    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--preset", default="cpu")
    pre.add_argument("--resume", default="")
    pre.add_argument("--teacher", default="")
    pre.add_argument("--init-from", default="")
    known, rest = pre.parse_known_args(argv)
    if known.preset not in PRESETS:
        raise ConfigError(f"unknown preset {known.preset!r}; expected one of {sorted(PRESETS)}")
    if known.init_from and (known.resume or known.teacher):
        raise ConfigError(
            f"--init-from {known.init_from} starts a new run from a checkpoint's networks; it does not go with "
            "--resume (which goes on with one) nor --teacher (a student starts from its teacher by itself)"
        )
    if known.resume:  # a resumed run starts from its checkpoint's config; only bookkeeping may change
        if known.teacher:
            raise ConfigError("--resume goes on with the checkpoint's own teacher; drop --teacher")
        base, _ = load_train_cfg(known.resume)
        base.resume = known.resume
        prog = f"vmts train --resume {known.resume}"
    elif known.init_from:  # a fine-tune starts from the checkpoint's settings, which the options change
        base, _ = load_train_cfg(known.init_from)
        base.resume, base.init_from = "", known.init_from
        prog = f"vmts train --init-from {known.init_from}"
    elif known.teacher:  # a student starts from its teacher's env and network sizes
        base = student_train_cfg(_option(rest, "--method") or "vmts_student", known.teacher)
        prog = f"vmts train --teacher {known.teacher}"
    else:
        base, prog = preset(known.preset), f"vmts train --preset {known.preset}"
    description = (
        f"Train a method of the registry. --preset {{{','.join(PRESETS)}}} (default cpu) picks the starting "
        "config: cpu = 1024 robots on flat ground and small networks for 2 CPU cores, cpu_terrain = the same on "
        "the terrain curriculum, gpu = 4096 robots on the curriculum with MuJoCo Warp physics and the field's "
        "networks on CUDA, smoke = a few seconds. "
        "--resume CKPT continues a run from its checkpoint's config, in its folder, up to --max-iterations in "
        "total. --init-from CKPT fine-tunes: a new run from the checkpoint's networks and settings, which the "
        "options below change (another terrain mix, randomization). --method <student> --teacher CKPT distils a "
        "teacher checkpoint into a depth student (starting "
        "from the teacher's env with the depth camera on and 256 robots). The options below override the preset."
    )
    cfg = tyro.cli(TrainCfg, default=base, args=rest, prog=prog, description=description)
    trainer = Trainer(cfg)
    if trainer.is_main:  # rank 0 of a data-parallel run (torchrun), or the only process
        print(f"run folder: {trainer.run_dir}", flush=True)
    try:
        last = trainer.learn()
    finally:
        trainer.close()
    if trainer.is_main:
        print(f"last checkpoint: {last}")
    return 0 if trainer.stop_signal is None else 128 + int(trainer.stop_signal)  # the shell's convention


def _option(argv: list[str], name: str) -> str | None:
    """The value of ``--name VALUE`` or ``--name=VALUE`` in ``argv`` (the last one), or None."""
    value = None
    for i, a in enumerate(argv):
        if a == name and i + 1 < len(argv):
            value = argv[i + 1]
        elif a.startswith(name + "="):
            value = a.split("=", 1)[1]
    return value


def _eval(argv: list[str]) -> int:
    from vmts.evaluation.evaluate import EvalCfg, run_eval_cli

    return run_eval_cli(tyro.cli(EvalCfg, args=argv, prog="vmts eval"))


def _play(argv: list[str]) -> int:
    from vmts.evaluation.play import PlayCfg, play

    play(tyro.cli(PlayCfg, args=argv, prog="vmts play"))
    return 0


def _terrain(argv: list[str]) -> int:
    from vmts.terrain.picture import TerrainPictureCfg, draw_world

    draw_world(tyro.cli(TerrainPictureCfg, args=argv, prog="vmts terrain"))
    return 0


def _depth(argv: list[str]) -> int:
    from vmts.evaluation.depth_video import DepthVideoCfg, record_depth

    record_depth(tyro.cli(DepthVideoCfg, args=argv, prog="vmts depth"))
    return 0


def _export(argv: list[str]) -> int:
    from vmts.deploy.export import ExportCfg, export_policy

    for path in export_policy(tyro.cli(ExportCfg, args=argv, prog="vmts export")).values():
        print(f"wrote {path}")
    return 0


def _sim2sim(argv: list[str]) -> int:
    from vmts.deploy.sim2sim import Sim2SimCfg, run_sim2sim_cli

    return run_sim2sim_cli(tyro.cli(Sim2SimCfg, args=argv, prog="vmts sim2sim"))


def _deploy(argv: list[str]) -> int:
    from vmts.deploy.deploy import DeployCfg, run_deploy_cli

    return run_deploy_cli(tyro.cli(DeployCfg, args=argv, prog="vmts deploy"))


def _sim_robot(argv: list[str]) -> int:
    from vmts.deploy.sim_robot import SimRobotCfg, run_sim_robot_cli

    return run_sim_robot_cli(tyro.cli(SimRobotCfg, args=argv, prog="vmts sim-robot"))


def _slim(argv: list[str]) -> int:
    from vmts.training.checkpoint import slim_checkpoint
    from vmts.training.metrics_csv import compress_metrics

    ap = argparse.ArgumentParser(
        prog="vmts slim",
        description="Make a finished run's files small, in place: a checkpoint loses its optimizer state (it "
        "evaluates, exports and plays as before, but a run cannot resume from it); a metrics.csv is gzipped "
        "to metrics.csv.gz (vmts plot reads it, a run resumed in its folder unzips it).",
    )
    ap.add_argument("files", nargs="+", help="model_*.pt and metrics.csv files")
    args = ap.parse_args(argv)
    for path in args.files:
        if Path(path).name == "metrics.csv":
            before, after = compress_metrics(path)
        else:
            before, after = slim_checkpoint(path)
        print(f"{path}: {before / 1e6:.2f} MB -> {after / 1e6:.2f} MB")
    return 0


def _reproduce(argv: list[str]) -> int:
    from vmts.reproduce import ReproduceCfg, run_reproduce_cli

    return run_reproduce_cli(tyro.cli(ReproduceCfg, args=argv, prog="vmts reproduce"))


def _plot(argv: list[str]) -> int:
    from vmts.evaluation.curves import PlotCfg, plot_curves

    plot_curves(tyro.cli(PlotCfg, args=argv, prog="vmts plot"))
    return 0


COMMANDS = {
    "train": _train,
    "eval": _eval,
    "play": _play,
    "plot": _plot,
    "terrain": _terrain,
    "depth": _depth,
    "export": _export,
    "sim2sim": _sim2sim,
    "deploy": _deploy,
    "sim-robot": _sim_robot,
    "slim": _slim,
    "reproduce": _reproduce,
}


USAGE = (
    "usage: vmts {train,eval,play,plot,terrain,depth,export,sim2sim,deploy,sim-robot,slim,reproduce} [options]"
    "   (vmts <command> --help)"
)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``vmts`` console script."""
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in ("-h", "--help"):
        print(USAGE)  # asked for: stdout, success
        return 0
    if not argv or argv[0] not in COMMANDS:
        if argv:
            print(f"vmts: unknown command {argv[0]!r}; expected one of {sorted(COMMANDS)}", file=sys.stderr)
        print(USAGE, file=sys.stderr)
        return 2
    try:
        return COMMANDS[argv[0]](argv[1:])
    except ConfigError as exc:  # bad config values, unknown names, bad checkpoints: one line; a bug keeps its traceback
        print(f"vmts {argv[0]}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C outside training (which saves and stops on its own)
        print(f"vmts {argv[0]}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
