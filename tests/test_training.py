import json
import re

import pytest
import torch

from vmts.cli import main
from vmts.evaluation.evaluate import EvalCfg, evaluate
from vmts.training.checkpoint import CheckpointError, load_checkpoint
from vmts.training.config import preset, validate_train_cfg
from vmts.training.runner import Trainer


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    cfg = preset("smoke")
    cfg.env.nthread = 1
    t = Trainer(cfg, run_dir=run)
    last = t.learn()
    t.close()
    return run, last


def test_smoke_training_writes_run_folder(trained):
    run, last = trained
    assert last.name == "model_2.pt"
    assert (run / "model_1.pt").is_file()
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["env"]["num_envs"] == 16
    rows = (run / "metrics.csv").read_text().strip().splitlines()
    assert len(rows) == 3 and "samples_per_s" in rows[0]


def test_checkpoint_round_trip_and_resume(trained, tmp_path):
    run, last = trained
    data = load_checkpoint(last)
    assert data["iter"] == 2
    for v in data["actor_state_dict"].values():
        assert torch.isfinite(v).all()
    cfg = preset("smoke")
    cfg.env.nthread = 1
    cfg.resume = str(last)
    cfg.max_iterations = 3  # the total: one more iteration after the checkpoint's 2
    t = Trainer(cfg, run_dir=tmp_path)
    for k, v in t.alg.save()["actor_state_dict"].items():
        torch.testing.assert_close(v, data["actor_state_dict"][k])
    assert t.learn().name == "model_3.pt"
    t.close()


def test_init_from_fine_tunes_a_checkpoint_in_a_new_run(trained, tmp_path):
    _, last = trained
    data = load_checkpoint(last)
    cfg = preset("smoke")
    cfg.env.nthread = 1
    cfg.init_from = str(last)
    cfg.env.randomization.friction = (0.6, 1.0)  # a fine-tune's own settings: refused by --resume
    cfg.max_iterations = 1
    t = Trainer(cfg, run_dir=tmp_path)
    assert t.iteration == 0
    for k, v in t.alg.save()["actor_state_dict"].items():
        torch.testing.assert_close(v, data["actor_state_dict"][k])
    assert t.learn().name == "model_1.pt"
    t.close()
    assert json.loads((tmp_path / "config.json").read_text())["init_from"] == str(last)


def test_init_from_refuses_another_method_and_resume(trained, tmp_path, capsys):
    _, last = trained
    cfg = preset("smoke")
    cfg.env.nthread = 1
    cfg.method, cfg.init_from = "ts_teacher", str(last)
    with pytest.raises(CheckpointError, match="is of method 'blind', expected method 'ts_teacher'"):
        Trainer(cfg, run_dir=tmp_path)
    assert main(["train", "--init-from", str(last), "--resume", str(last)]) == 2
    assert "does not go with --resume" in capsys.readouterr().err


def test_eval_reports_protocol_metrics(trained):
    _, last = trained
    out = evaluate(EvalCfg(checkpoint=str(last), num_envs=4, duration_s=0.5))
    for key in ("policy", "zero_action"):
        m = out[key]
        assert 0.0 <= m["survival_time_s"] <= 0.5 + 1e-6
        assert m["lin_vel_error_m_s"] >= 0.0 and m["base_height_error_m"] >= 0.0


def test_missing_and_corrupt_checkpoints(tmp_path):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(bad)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(CheckpointError, match="not a vmts checkpoint"):
        load_checkpoint(other)


def test_checkpoints_refuse_arbitrary_objects(tmp_path):
    evil = tmp_path / "evil.pt"
    torch.save({"actor_state_dict": {}, "critic_state_dict": {}, "iter": 0, "train_cfg": object()}, evil)
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(evil)


def test_cli_errors_name_the_value(capsys, tmp_path):
    assert main(["train", "--preset", "turbo"]) == 2
    assert "unknown preset 'turbo'" in capsys.readouterr().err
    assert main(["train", "--preset", "smoke", "--env.num-envs", "-4", "--log-root", str(tmp_path)]) == 2
    assert "num_envs must be a positive integer, got -4" in capsys.readouterr().err
    assert main(["eval", "--checkpoint", str(tmp_path / "missing.pt")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["fly"]) == 2


def test_bad_train_values():
    cfg = preset("smoke")
    cfg.max_iterations = 0
    with pytest.raises(ValueError, match="max_iterations must be an integer >= 1, got 0"):
        validate_train_cfg(cfg)
    cfg = preset("smoke")
    cfg.device = "tpu"
    with pytest.raises(ValueError, match="device must be 'cpu' or 'cuda"):
        validate_train_cfg(cfg)


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("gradient_length", 0, "student.gradient_length must be an integer >= 1, got 0"),
        ("rnn_hidden_dim", True, "student.rnn_hidden_dim must be an integer >= 1, got True"),
        ("num_learning_epochs", 1.5, "student.num_learning_epochs must be an integer >= 1, got 1.5"),
        ("bt_coef", -0.1, "student.bt_coef must be >= 0, got -0.1"),
        ("height_map_coef", -1.0, "student.height_map_coef must be >= 0, got -1.0"),
        ("learning_rate", 0.0, "student.learning_rate must be > 0, got 0.0"),
        ("teacher_rollout_fraction", 1.5, "student.teacher_rollout_fraction must be in [0, 1], got 1.5"),
        ("lr_schedule", "linear", "student.lr_schedule must be one of ['constant', 'cosine'], got 'linear'"),
        ("final_learning_rate", -1e-4, "student.final_learning_rate must be >= 0, got -0.0001"),
        ("lr_decay_iterations", 0, "student.lr_decay_iterations must be an integer >= 1, got 0"),
    ],
)
def test_bad_student_values(field, value, words):
    cfg = preset("smoke")
    setattr(cfg.student, field, value)
    with pytest.raises(ValueError, match=re.escape(words)):
        validate_train_cfg(cfg)


def test_terrain_training_and_per_type_eval(tmp_path):
    cfg = preset("smoke")
    cfg.env.nthread = 1
    cfg.env.num_envs = 14
    cfg.env.terrain.kind = "curriculum"
    cfg.env.terrain.num_levels = 2
    cfg.env.terrain.num_cols = 7
    cfg.env.terrain.proportions = dict.fromkeys(cfg.env.terrain.proportions, 1.0)
    t = Trainer(cfg, run_dir=tmp_path)
    last = t.learn()
    t.close()
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0]
    assert "Curriculum/terrain_level" in header or "mean_reward" in header
    out = evaluate(
        EvalCfg(checkpoint=str(last), num_envs=14, duration_s=0.3, terrain_level=1, zero_action_baseline=False)
    )
    per_type = out["policy"]["per_terrain_type"]
    assert set(per_type) == {
        "plane",
        "slope_up",
        "slope_down",
        "rough",
        "stairs_up",
        "stairs_down",
        "obstacles",
    }
    assert sum(v["num_robots"] for v in per_type.values()) == 14


@pytest.mark.parametrize("name", ["flat_blind/model_2609.pt", "terrain_blind/model_2096.pt"])
def test_committed_checkpoints_keep_loading(name):
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "results" / name
    if not path.is_file():
        pytest.skip(f"{path} is not in this checkout")
    out = evaluate(EvalCfg(checkpoint=str(path), num_envs=7, duration_s=0.1, zero_action_baseline=False))
    assert out["policy"]["survival_time_s"] > 0.0  # written before the method registry: rebuilt as blind
