import math

import pytest
import torch
from tensordict import TensorDict

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.envs.nan_guard import finite_rows as _finite_rows
from vmts.training.methods import get_method


def test_the_env_hands_over_just_the_observed_groups(small_env_cfg):
    env = LocomotionEnv(small_env_cfg, observed_groups=["policy", "critic"])
    obs, *_ = env.step(torch.zeros(4, 6))
    assert sorted(obs.keys()) == ["critic", "policy"] == sorted(env.get_observations().keys())
    full = LocomotionEnv(small_env_cfg)  # the same seed: the same observations where both have them
    full_obs, *_ = full.step(torch.zeros(4, 6))
    assert set(full_obs.keys()) == set(full.obs_groups) and set(env.obs_groups) == set(full.obs_groups)
    for k in ("policy", "critic"):
        torch.testing.assert_close(obs[k], full_obs[k])
    env.close()
    full.close()


def test_an_unknown_observed_group_is_refused(small_env_cfg):
    with pytest.raises(ValueError, match=r"observed_groups \['depth'\] are not observation groups"):
        LocomotionEnv(small_env_cfg, observed_groups=["policy", "depth"])  # no camera


def test_a_method_observes_what_its_actor_critic_teacher_and_losses_read():
    assert get_method("blind").observed_groups == ("policy", "critic")
    assert get_method("vmts_teacher").observed_groups == (
        "policy",
        "privileged",
        "height_map",
        "terrain_type",
        "critic",
    )
    assert get_method("ts_student").observed_groups == (
        "policy",
        "proprio_history",
        "depth",
        "privileged",
        "height_map",
        "terrain_type",  # the distillation's loss can weigh each robot by it (student.terrain_loss_weights)
    )
    assert get_method("pie").observed_groups[-3:] == ("critic", "estimator_targets", "height_map")


def test_non_finite_observation_rows_are_found():
    obs = TensorDict({"a": torch.zeros(4, 3), "b": torch.ones(4, 2, 2)}, batch_size=[4])
    assert _finite_rows(obs).tolist() == [True] * 4
    obs["a"][2, 1] = math.nan
    obs["b"][0, 1, 0] = -math.inf
    assert _finite_rows(obs).tolist() == [False, True, False, True]
    huge = TensorDict({"a": torch.full((3, 2), 3e38)}, batch_size=[3])  # finite, but its sum overflows
    assert _finite_rows(huge).tolist() == [True] * 3


def test_flat_ground_is_never_scanned_and_reads_zero():
    cfg = EnvCfg(num_envs=2, nthread=1, seed=1)
    env = LocomotionEnv(cfg)
    asked, height = [], env.terrain.height
    env.terrain.height = lambda xy, ids=None: asked.append(tuple(xy.shape)) or height(xy, ids)
    env.step(torch.zeros(2, 6))
    assert asked and all(shape[1] != env.height_points_b.shape[0] for shape in asked)  # feet only, no grid
    assert torch.equal(env.ground_heights, torch.zeros_like(env.ground_heights))
    torch.testing.assert_close(env.base_height, env.base_pos_w[:, 2])
    env.close()
