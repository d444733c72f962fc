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
