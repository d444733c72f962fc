import pytest
import torch

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.envs.config import validate_env_cfg
from vmts.envs.observations import group_layout
from vmts.envs.terminations import TERMINATION_CAUSES


@pytest.fixture(scope="module")
def env():
    e = LocomotionEnv(EnvCfg(num_envs=4, nthread=1, seed=3))
    yield e
    e.close()


def test_observation_layout_is_derived(env):
    layout = group_layout(env, env.obs_groups["policy"])
    assert [n for n, _ in layout] == [
        "base_ang_vel",
        "projected_gravity",
        "joint_pos",
        "joint_vel",
        "last_action",
        "commands",
        "gait_phase",
    ]
    assert sum(k for _, k in layout) == 29
    obs = env.get_observations()
    assert obs["policy"].shape == (4, 29)
    critic = sum(k for _, k in group_layout(env, env.obs_groups["critic"]))
    assert obs["critic"].shape == (4, critic) and critic == 29 + 3 + 8 + 2 + 121
    assert obs["privileged"].shape == (4, 13) and obs["height_map"].shape == (4, 121)
    assert obs["terrain_type"].shape == (4, 4)  # the paper's 4 categories (env.terrain_categories)


def test_step_shapes_and_timeouts():
    cfg = EnvCfg(num_envs=2, nthread=1, episode_length_s=0.1)
    cfg.termination.max_tilt_rad = 3.2  # never terminate by tilt
    cfg.termination.min_base_height_m = -1.0
    cfg.termination.contact_force_n = 1e9
    e = LocomotionEnv(cfg)
    for _ in range(5):
        obs, rew, done, extras = e.step(torch.zeros(2, 6))
        assert rew.shape == (2,) and done.shape == (2,)
    assert done.all() and extras["time_outs"].all()  # 5 steps x 0.02 s = 0.1 s
    assert extras["log"]["Episode_Termination/time_out"] == 1.0 and extras["log"]["Episode_Termination/tilt"] == 0.0
    assert "Episode_Reward/tracking_lin_vel" in extras["log"]
    assert (e.episode_length_buf == 0).all()
    e.close()


def test_fall_terminates_not_timeout():
    e = LocomotionEnv(EnvCfg(num_envs=2, nthread=1, seed=1))
    ended = torch.zeros(2, dtype=torch.bool)
    for _ in range(150):  # zero action: the point-foot robot topples within ~1 s
        _, _, done, extras = e.step(torch.zeros(2, 6))
        assert not extras["time_outs"].any()
        causes = extras["termination_causes"]
        assert tuple(causes) == TERMINATION_CAUSES
        assert torch.equal(torch.stack(list(causes.values())).any(dim=0), done)  # every fall has a cause
        ended |= done
    assert ended.all()
    e.close()


@pytest.mark.parametrize(
    ("field", "value", "cause"),
    [("min_base_height_m", 10.0, "low_base"), ("max_tilt_rad", -1.0, "tilt"), ("contact_force_n", -1.0, None)],
)
def test_each_termination_cause_alone(field, value, cause):
    """A threshold every state crosses ends every episode on the first step, by that cause alone.

    A contact force is >= 0, so a threshold of -1 N makes base and abad "in contact" at once.
    """
    cfg = EnvCfg(num_envs=2, nthread=1, seed=2)
    cfg.termination.max_tilt_rad, cfg.termination.min_base_height_m, cfg.termination.contact_force_n = 3.2, -1.0, 1e9
    setattr(cfg.termination, field, value)
    e = LocomotionEnv(cfg)
    _, _, done, extras = e.step(torch.zeros(2, 6))
    hit = {c for c, v in extras["termination_causes"].items() if v.all()}
    assert done.all() and hit == ({cause} if cause else {"base_contact", "abad_contact"})
    assert not any(v.any() for c, v in extras["termination_causes"].items() if c not in hit)
    log = extras["log"]
    assert {c for c in TERMINATION_CAUSES if log[f"Episode_Termination/{c}"] == 1.0} == hit
    assert log["Episode_Termination/time_out"] == 0.0
    e.close()


def test_commands_in_paper_ranges(env):
    c = env.commands
    assert (c[:, 0].abs() <= 0.5).all() and (c[:, 1].abs() <= 0.2).all() and (c[:, 2].abs() <= 0.5).all()


def test_bad_env_values():
    with pytest.raises(ValueError, match="num_envs must be a positive integer, got -3"):
        validate_env_cfg(EnvCfg(num_envs=-3))
    cfg = EnvCfg()
    cfg.rewards.weights = {"orientation": "heavy"}
    with pytest.raises(ValueError, match="reward weight 'orientation' must be a finite number, got 'heavy'"):
        validate_env_cfg(cfg)
    cfg.rewards.weights = {"levitation": 1.0}
    with pytest.raises(ValueError, match="unknown reward term 'levitation'"):
        validate_env_cfg(cfg)
    cfg = EnvCfg(robot="atlas")
    with pytest.raises(ValueError, match="unknown robot 'atlas'"):
        validate_env_cfg(cfg)
    cfg = EnvCfg()
    cfg.rewards.reward_set = "fancy"
    with pytest.raises(ValueError, match="unknown reward set 'fancy'"):
        validate_env_cfg(cfg)
