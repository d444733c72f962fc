"""Bad input through the real CLI entry point: exit 2, one line naming the value, no file touched.

Each case runs ``vmts.cli.main`` in a scratch folder holding a trained smoke run, a checkpoint of
the curriculum and a regular file; the folder's files (names, sizes, modification times) must be
the same after a refused command, and nothing may be left behind.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch

from vmts.cli import main
from vmts.training.config import preset
from vmts.training.runner import Trainer


def _train(run: Path, **env: object) -> Path:
    cfg = preset("smoke")
    cfg.env.nthread = 1
    cfg.max_iterations = 1
    for k, v in env.items():
        setattr(cfg.env.terrain, k, v)
    t = Trainer(cfg, run_dir=run)
    last = t.learn()
    t.close()
    return last


@pytest.fixture(scope="module")
def ws(tmp_path_factory) -> Path:
    """Scratch folder: run/ (flat smoke run), terrain_run/ (curriculum smoke run), afile (a file)."""
    root = tmp_path_factory.mktemp("ws")
    _train(root / "run")
    _train(root / "terrain_run", kind="curriculum", num_levels=4, num_cols=7, max_init_level=1)
    (root / "afile").write_text("not a folder\n")
    return root


def _snapshot(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(root.rglob("*"))}


CASES = {
    # name: (argv with {ws} for the scratch folder, words the message must contain)
    "eval --output where no file can be made": (
        ["eval", "--checkpoint", "{ws}/run/model_1.pt", "--output", "/proc/vmts/eval.json"],
        ["/proc", "cannot be created"],
    ),
    "export --output where no file can be made": (
        ["export", "--checkpoint", "{ws}/run/model_1.pt", "--output", "/proc/vmts/export"],
        ["/proc", "cannot be created"],
    ),
    "eval --output onto a checkpoint": (
        ["eval", "--checkpoint", "{ws}/run/model_1.pt", "--output", "{ws}/run/model_1.pt"],
        ["model_1.pt", ".json"],
    ),
    "eval --output onto a run's config.json": (
        ["eval", "--checkpoint", "{ws}/run/model_1.pt", "--output", "{ws}/run/config.json"],
        ["config.json", "not an output of this command"],
    ),
    "plot --output onto metrics.csv": (
        ["plot", "--run", "{ws}/run", "--output", "{ws}/run/metrics.csv"],
        ["metrics.csv", ".png"],
    ),
    "resume with another network size": (
        ["train", "--resume", "{ws}/run/model_1.pt", "--actor-hidden-dims", "64", "64", "--max-iterations", "3"],
        ["actor_hidden_dims", "[32, 32]", "[64, 64]"],
    ),
    "--log-root under a regular file": (
        ["train", "--preset", "smoke", "--log-root", "{ws}/afile/logs"],
        ["afile", "is a file"],
    ),
    "eval --output under a regular file": (
        ["eval", "--checkpoint", "{ws}/run/model_1.pt", "--output", "{ws}/afile/e.json"],
        ["afile", "is a file"],
    ),
    "eval --duration-s inf": (
        ["eval", "--checkpoint", "{ws}/run/model_1.pt", "--duration-s", "inf"],
        ["duration_s", "inf"],
    ),
    "play --fps 0": (["play", "--fps", "0", "--output", "{ws}/p.mp4"], ["--fps", "0"]),
    "terrain --resolution-m 0": (["terrain", "--resolution-m", "0", "--output", "{ws}/t.png"], ["--resolution-m", "0"]),
    "max-init-level above the levels": (
        ["train", "--preset", "smoke", "--log-root", "{ws}/logs", "--env.terrain.kind", "curriculum"]
        + ["--env.terrain.max-init-level", "50"],
        ["max_init_level", "50", "9"],
    ),
    "eval --protocol unknown": (
        ["eval", "--checkpoint", "{ws}/terrain_run/model_1.pt", "--protocol", "papr"],
        ["'papr'", "tile", "paper"],
    ),
    "eval --protocol paper on a flat-ground checkpoint": (
        ["eval", "--checkpoint", "{ws}/run/model_1.pt", "--protocol", "paper"],
        ["flat ground", "curriculum"],
    ),
    "eval --friction-combine max": (
        ["eval", "--checkpoint", "{ws}/run/model_1.pt", "--friction-combine", "max"],
        ["--friction-combine", "'max'", "'average'"],
    ),
    "eval --num-seeds 0": (
        ["eval", "--checkpoint", "{ws}/run/model_1.pt", "--num-seeds", "0"],
        ["num_seeds", "got 0"],
    ),
    "eval --terrain-level -5": (
        ["eval", "--checkpoint", "{ws}/terrain_run/model_1.pt", "--terrain-level", "-5"],
        ["terrain_level", "-5", "[0, 3]"],
    ),
    "eval --terrain-level on a flat checkpoint": (
        ["eval", "--checkpoint", "{ws}/run/model_1.pt", "--terrain-level", "3"],
        ["terrain_level", "3", "flat"],
    ),
    "terrain --terrain.kind bogus": (["terrain", "--terrain.kind", "bogus", "--output", "{ws}/t.png"], ["bogus"]),
    "terrain --perspective-level 99": (
        ["terrain", "--perspective-level", "99", "--output", "{ws}/t.png"],
        ["99", "[0, 9]"],
    ),
    "play --command nan": (["play", "--command", "nan", "0", "0", "--output", "{ws}/p.mp4"], ["--command", "nan"]),
    "play --output x.avi": (["play", "--output", "{ws}/x.avi"], ["x.avi", ".mp4"]),
    "play --duration-s -1": (["play", "--duration-s", "-1", "--output", "{ws}/p.mp4"], ["--duration-s", "-1"]),
    "play --width 0": (["play", "--width", "0", "--output", "{ws}/p.mp4"], ["--width", "0"]),
    "depth --duration-s 0": (["depth", "--duration-s", "0", "--output", "{ws}/d.mp4"], ["--duration-s", "0"]),
    "depth --height 0": (["depth", "--height", "0", "--output", "{ws}/d.mp4"], ["--height", "0", "40"]),
    "a folder as checkpoint": (["eval", "--checkpoint", "{ws}/run"], ["is a folder", "model_1.pt"]),
    "train --env.num-envs 100000000": (
        ["train", "--preset", "smoke", "--log-root", "{ws}/logs", "--env.num-envs", "100000000"],
        ["100000000", "GiB"],
    ),
    "eval --num-envs 100000000": (
        ["eval", "--checkpoint", "{ws}/run/model_1.pt", "--num-envs", "100000000"],
        ["100000000", "GiB"],
    ),
    "train --env.randomization.explicit-pd-prob 1.5": (
        ["train", "--preset", "smoke", "--log-root", "{ws}/logs", "--env.randomization.explicit-pd-prob", "1.5"],
        ["explicit_pd_prob", "1.5", "[0, 1]"],
    ),
    "train --env.randomization.friction-combine max": (
        ["train", "--preset", "smoke", "--log-root", "{ws}/logs", "--env.randomization.friction-combine", "max"],
        ["friction_combine", "'max'", "'average'"],
    ),
    "train --env.randomization.ground-friction -1": (
        ["train", "--preset", "smoke", "--log-root", "{ws}/logs", "--env.randomization.ground-friction", "-1"],
        ["ground_friction", "-1", ">= 0"],
    ),
    "train --env.height-map.shift-m -0.05": (
        ["train", "--preset", "smoke", "--log-root", "{ws}/logs", "--env.height-map.shift-m", "-0.05"],
        ["env.height_map.shift_m", "-0.05", ">= 0"],
    ),
    "explicit PD robots on MuJoCo Warp": (
        ["train", "--preset", "smoke", "--log-root", "{ws}/logs", "--env.randomization.explicit-pd-prob", "0.5"]
        + ["--env.sim.backend", "mujoco_warp"],
        ["explicit_pd_prob", "mujoco_cpu", "mujoco_warp"],
    ),
    "terrain --terrain.num-levels 1000000": (
        ["terrain", "--terrain.num-levels", "1000000", "--output", "{ws}/t.png"],
        ["1000000", "2000"],
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_is_one_clear_line_and_touches_nothing(name, ws, capsys):
    argv, words = CASES[name]
    before = _snapshot(ws)
    assert main([a.replace("{ws}", str(ws)) for a in argv]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1, err
    assert err[0].startswith(f"vmts {argv[0]}: error: ")
    for w in words:
        assert w in err[0], (w, err[0])
    assert _snapshot(ws) == before  # nothing changed, nothing left behind (no empty run folder either)


def test_bad_metrics_csv_names_file_and_column(ws, tmp_path, capsys):
    (tmp_path / "metrics.csv").write_text("iteration,wall_s\n1,abc\n")
    assert main(["plot", "--run", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "metrics.csv" in err and "'wall_s'" in err and "'abc'" in err


def test_cuda_device_without_cuda_is_refused(capsys, tmp_path):
    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    assert main(["train", "--preset", "smoke", "--device", "cuda", "--log-root", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "'cuda'" in err and "no CUDA" in err and "\n" not in err
    assert not any(tmp_path.iterdir())


def test_train_help_lists_the_presets(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    out = capsys.readouterr().out
    assert "--preset" in out and "cpu_terrain" in out and "smoke" in out


def test_eval_output_is_written_atomically_and_overwrites_only_eval_json(ws, tmp_path, capsys):
    out = tmp_path / "e.json"
    argv = ["eval", "--checkpoint", str(ws / "run" / "model_1.pt"), "--num-envs", "2", "--duration-s", "0.1"]
    assert main([*argv, "--output", str(out)]) == 0
    first = out.read_text()
    assert main([*argv, "--output", str(out), "--seed", "5"]) == 0  # its own kind: overwritten
    assert out.read_text() != first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.json"]  # no temporary file left


def test_resume_removes_leftover_temporary_checkpoints(ws, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(ws / "run", run)
    (run / "model_7.pt.tmp").write_bytes(b"half a checkpoint")
    cfg = preset("smoke")
    cfg.env.nthread = 1
    cfg.resume = str(run / "model_1.pt")
    cfg.max_iterations = 2
    t = Trainer(cfg)
    assert t.run_dir == run and not (run / "model_7.pt.tmp").exists()
    t.close()


def test_help_goes_to_stdout_and_an_unknown_command_to_stderr(capsys):
    from vmts.cli import main

    assert main(["--help"]) == 0
    out = capsys.readouterr()
    assert out.out.startswith("usage: vmts") and out.err == ""
    assert main(["bogus"]) == 2
    assert "unknown command 'bogus'" in capsys.readouterr().err


def test_ctrl_c_outside_training_is_one_line_and_exit_130(capsys, monkeypatch):
    from vmts import cli

    def interrupted(argv: list[str]) -> int:
        raise KeyboardInterrupt

    monkeypatch.setitem(cli.COMMANDS, "eval", interrupted)
    assert cli.main(["eval"]) == 130
    assert capsys.readouterr().err == "vmts eval: interrupted\n"


def test_bad_input_exits_2_in_one_line_and_a_bug_keeps_its_traceback(capsys, monkeypatch):
    from vmts import cli
    from vmts.errors import ConfigError

    def bad_input(argv: list[str]) -> int:
        raise ConfigError("--x is 3, expected at most 2")

    def bug(argv: list[str]) -> int:
        return int("not a number")  # a ValueError from deep inside, not a user's mistake

    monkeypatch.setitem(cli.COMMANDS, "eval", bad_input)
    assert cli.main(["eval"]) == 2
    assert capsys.readouterr().err == "vmts eval: error: --x is 3, expected at most 2\n"
    monkeypatch.setitem(cli.COMMANDS, "eval", bug)
    with pytest.raises(ValueError, match="invalid literal"):
        cli.main(["eval"])


def test_eval_summary_line_quotes_the_headline_figures():
    from vmts.evaluation.evaluate import summary_line

    result = {
        "method": "blind",
        "iteration": 7,
        "seeds": [1, 2, 3],
        "policy": {"survival_time_s": 12.34, "lin_vel_error_m_s": 0.2, "base_height_error_m": 0.01},
        "policy_ci95": {"survival_time_s": 1.0},
    }
    assert summary_line(result) == (
        "summary: survival 12.3 +- 1.0 s, velocity error 0.200 m/s, height error 0.0100 m "
        "(blind, iteration 7, 3 seed(s))"
    )
