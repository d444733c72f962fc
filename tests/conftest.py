import os

import pytest
import torch

os.environ.setdefault("MUJOCO_GL", "egl")
torch.set_num_threads(1)


@pytest.fixture
def small_env_cfg():
    from vmts.envs.config import EnvCfg

    cfg = EnvCfg(num_envs=4, nthread=1, seed=7)
    return cfg


def _small_camera(cfg) -> None:
    cfg.env.depth_camera.width, cfg.env.depth_camera.height, cfg.env.depth_camera.history_length = 24, 16, 4


@pytest.fixture(scope="session")
def policy_exports(tmp_path_factory):
    """Export folders of a Blind policy, a VMTS student (and its teacher) and PIE, one smoke iteration each."""
    from vmts.cli import main
    from vmts.training.config import preset
    from vmts.training.runner import Trainer
    from vmts.training.students import student_train_cfg

    runs = {}
    base = preset("smoke")
    base.env.terrain.kind = "curriculum"
    base.env.terrain.num_levels, base.env.terrain.num_cols, base.env.nthread = 2, 7, 1
    for method in ("blind", "vmts_teacher", "pie"):
        cfg = preset("smoke")
        cfg.env.terrain = base.env.terrain
        cfg.env.nthread, cfg.method, cfg.max_iterations = 1, method, 1
        if method == "pie":
            cfg.env.num_envs = 4
            _small_camera(cfg)
        t = Trainer(cfg, run_dir=tmp_path_factory.mktemp(method))
        runs[method] = t.learn()
        t.close()
    s = student_train_cfg("vmts_student", str(runs["vmts_teacher"]))
    s.env.num_envs, s.env.nthread = 4, 1
    _small_camera(s)
    s.max_iterations, s.num_steps_per_env, s.student.gradient_length, s.max_minutes = 1, 8, 8, 0.0
    t = Trainer(s, run_dir=tmp_path_factory.mktemp("student"))
    runs["vmts_student"] = t.learn()
    t.close()
    out = {}
    for method, ckpt in runs.items():
        folder = tmp_path_factory.mktemp(f"export_{method}")
        assert main(["export", "--checkpoint", str(ckpt), "--output", str(folder)]) == 0
        out[method] = (ckpt, folder)
    return out
