"""What a run folder and its checkpoints carry: the code of the run; slim checkpoints evaluate, not resume."""

from __future__ import annotations

import shutil

import pytest
import torch

from vmts.cli import main
from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.policy import load_policy, load_train_cfg
from vmts.training.checkpoint import CheckpointError, load_checkpoint
from vmts.training.runner import Trainer


@pytest.mark.parametrize("method", ["blind", "vmts_student"])
def test_a_slim_checkpoint_loads_for_evaluation_and_export_but_not_for_resume(method, policy_exports, tmp_path, capsys):
    ckpt = tmp_path / "model_1.pt"
    shutil.copy(policy_exports[method][0], ckpt)
    before = ckpt.stat().st_size
    assert main(["slim", str(ckpt)]) == 0
    assert "MB ->" in capsys.readouterr().out
    data = load_checkpoint(ckpt)
    assert data["slim"] and "optimizer_state_dict" not in data and ckpt.stat().st_size < 0.75 * before
    train_cfg, data = load_train_cfg(ckpt)
    train_cfg.env.num_envs, train_cfg.env.nthread = 1, 1
    env = LocomotionEnv(train_cfg.env)
    policy = load_policy(data, train_cfg, env)
    assert policy(env.get_observations()).shape == (1, 6)
    env.close()
    assert main(["export", "--checkpoint", str(ckpt), "--output", str(tmp_path / "export")]) == 0
    train_cfg.resume = str(ckpt)
    with pytest.raises(CheckpointError, match="was slimmed"):
        Trainer(train_cfg)


def test_a_run_records_the_code_that_made_it(policy_exports):
    run = policy_exports["blind"][0].parent
    text = (run / "git" / "vmts.diff").read_text()
    assert text.startswith("--- git commit ---\n") or text.startswith("--- no git checkout ---\n")
    if text.startswith("--- git commit"):
        assert len(text.splitlines()[1]) == 40 and "--- git diff ---" in text  # the commit's hash, then the diff


def test_the_progress_line_after_resume_shows_no_nan(tmp_path, capsys):
    from vmts.training.config import preset

    cfg = preset("smoke")
    cfg.max_iterations, cfg.env.nthread = 1, 1
    t = Trainer(cfg, run_dir=tmp_path)
    last = t.learn()
    t.close()
    capsys.readouterr()
    cfg = preset("smoke")
    cfg.max_iterations, cfg.env.nthread, cfg.resume = 2, 1, str(last)
    t = Trainer(cfg)
    t.learn()
    t.close()
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("it "))
    assert "nan" not in line and "reward       - | ep len     -" in line, line  # no episode ended in it


def test_metrics_cells_and_a_gzipped_run_that_plots_and_resumes(tmp_path, capsys):
    from vmts.evaluation.curves import read_metrics
    from vmts.training.config import preset
    from vmts.training.metrics_csv import cell

    assert [cell(v) for v in (3.0, 0.1 + 0.2, 2.470076338887274e-19, -5.250182019546628, None)] == [
        "3",
        "0.3",
        "2.470076e-19",
        "-5.250182",
        "",
    ]
    cfg = preset("smoke")
    cfg.max_iterations, cfg.env.nthread = 2, 1
    t = Trainer(cfg, run_dir=tmp_path)
    last = t.learn()
    t.close()
    plain = read_metrics(tmp_path)
    assert main(["slim", str(tmp_path / "metrics.csv")]) == 0
    assert not (tmp_path / "metrics.csv").exists() and (tmp_path / "metrics.csv.gz").is_file()
    assert read_metrics(tmp_path).keys() == plain.keys()
    assert read_metrics(tmp_path)["iteration"] == [1.0, 2.0]
    with pytest.raises(ValueError, match="already holds a run's metrics.csv"):
        Trainer(cfg, run_dir=tmp_path)  # a fresh run refuses the folder of a compressed run too
    cfg = preset("smoke")
    cfg.max_iterations, cfg.env.nthread, cfg.resume = 3, 1, str(last)
    t = Trainer(cfg)
    t.learn()
    t.close()
    assert not (tmp_path / "metrics.csv.gz").exists()  # unzipped, then appended to
    assert read_metrics(tmp_path)["iteration"] == [1.0, 2.0, 3.0]
    assert main(["slim", str(tmp_path / "config.json")]) != 0  # neither a checkpoint nor a metrics.csv


def test_training_flushes_subnormal_floats(tmp_path):
    from vmts.training.config import preset

    torch.set_flush_denormal(False)
    assert (torch.tensor([1e-39]) * 1.0).item() != 0.0  # a subnormal float survives by default
    cfg = preset("smoke")
    cfg.max_iterations, cfg.env.nthread = 1, 1
    Trainer(cfg, run_dir=tmp_path).close()
    assert (torch.tensor([1e-39]) * 1.0).item() == 0.0  # the trainer flushes them: x86 computes them slowly
