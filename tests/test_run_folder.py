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


def test_training_flushes_subnormal_floats(tmp_path):
    from vmts.training.config import preset

    torch.set_flush_denormal(False)
    assert (torch.tensor([1e-39]) * 1.0).item() != 0.0  # a subnormal float survives by default
    cfg = preset("smoke")
    cfg.max_iterations, cfg.env.nthread = 1, 1
    Trainer(cfg, run_dir=tmp_path).close()
    assert (torch.tensor([1e-39]) * 1.0).item() == 0.0  # the trainer flushes them: x86 computes them slowly
