"""The paper's evaluation protocol: robot counts, worlds, statistics and the metrics of scripted robots."""

from __future__ import annotations

import copy
import dataclasses
import math
from types import SimpleNamespace

import pytest
import torch

from vmts.envs.config import CommandsCfg, EnvCfg
from vmts.evaluation.evaluate import EvalCfg, eval_env_cfg, evaluate, resolved, rollout_metrics
from vmts.evaluation.protocol import (
    aggregate_seeds,
    ci95,
    ideal_on_terrain_fraction,
    paired_share,
    paper_placement,
    paper_terrain_cfg,
    robot_counts,
    t_quantile_975,
)
from vmts.sensors.depth_artifacts import D435I
from vmts.terrain.config import TerrainCfg
from vmts.terrain.generator import column_types
from vmts.training.config import preset
from vmts.training.runner import Trainer

DOCUMENTED_COUNTS = {
    "plane": 13,
    "slope_up": 13,
    "slope_down": 13,
    "rough": 19,
    "stairs_up": 26,
    "stairs_down": 25,
    "obstacles": 19,
}


def test_default_proportions_give_the_documented_counts_at_128():
    counts = robot_counts(TerrainCfg().proportions, 128)
    assert counts == DOCUMENTED_COUNTS
    assert sum(counts.values()) == 128


def test_counts_skip_empty_types_and_refuse_no_share():
    assert robot_counts({"plane": 1.0, "rough": 0.0, "stairs_up": 3.0}, 10) == {"plane": 3, "stairs_up": 7}
    thirds = robot_counts({"plane": 1.0, "slope_up": 1.0, "rough": 1.0}, 128)
    assert thirds == {"plane": 43, "slope_up": 43, "rough": 42}
    with pytest.raises(ValueError, match="positive share"):
        robot_counts({"plane": 0.0}, 128)


def test_placement_one_column_per_type_rows_alternate():
    cols, rows = paper_placement({"plane": 3, "rough": 2}, num_levels=2)
    assert cols.tolist() == [0, 0, 0, 1, 1]
    assert rows.tolist() == [0, 1, 0, 0, 1]


def test_eval_world_keeps_types_difficulties_and_obstacle_density():
    train = TerrainCfg(kind="curriculum")
    world = paper_terrain_cfg(train)
    assert world.num_cols == 7 and world.num_levels == 2
    assert column_types(world) == list(range(7))  # column k is the k-th type, as paper_placement assumes
    assert world.difficulty(0) == pytest.approx(train.difficulty(3))
    assert world.difficulty(1) == pytest.approx(train.difficulty(6))
    # 20 obstacles on 64 - 4 m^2 of an 8 m tile -> 20 * (48^2 - 4) / 60 = 766.7 on a 48 m tile
    assert world.tile_size_m == 48.0 and world.types.obstacles.count == 767
    some = paper_terrain_cfg(TerrainCfg(kind="curriculum", proportions={"rough": 1.0, "stairs_down": 2.0}))
    assert some.num_cols == 2 and column_types(some) == [3, 5]


def test_bad_difficulties_are_named():
    from vmts.terrain.config import validate_terrain_cfg

    with pytest.raises(ValueError, match=r"2 numbers in \[0, 1\].*\[0.5, 1.5\]"):
        validate_terrain_cfg(TerrainCfg(kind="curriculum", num_levels=2, difficulties=(0.5, 1.5)))


def test_world_size_keeps_a_perfect_tracker_on_its_terrain():
    """48 m worlds hold >= 95% of a 100 s run on the terrain; training's 8 m tiles hold under 60%."""
    commands = CommandsCfg()
    assert ideal_on_terrain_fraction(commands, 48.0, seed=0) >= 0.95
    assert ideal_on_terrain_fraction(commands, 8.0, seed=0) < 0.6


def test_confidence_interval_against_hand_values():
    assert t_quantile_975(2) == 4.303
    assert t_quantile_975(1000) == pytest.approx(1.962, abs=1e-3)
    # mean 2, standard deviation 1, n = 3: 4.303 / sqrt(3)
    assert ci95([1.0, 2.0, 3.0]) == pytest.approx(4.303 / math.sqrt(3))
    assert ci95([5.0]) is None
    with pytest.raises(ValueError):
        t_quantile_975(0)


def test_aggregate_seeds_means_and_half_widths():
    runs = [
        {"lin_vel_error_m_s": 0.1, "per_terrain_type": {"plane": {"num_robots": 2, "lin_vel_error_m_s": 0.2}}},
        {"lin_vel_error_m_s": 0.3, "per_terrain_type": {"plane": {"num_robots": 2, "lin_vel_error_m_s": 0.4}}},
    ]
    means, cis = aggregate_seeds(runs)
    assert means["lin_vel_error_m_s"] == pytest.approx(0.2)
    assert cis["lin_vel_error_m_s"] == pytest.approx(12.706 * math.sqrt(0.02) / math.sqrt(2))
    assert means["per_terrain_type"]["plane"] == {"num_robots": 4, "lin_vel_error_m_s": pytest.approx(0.3)}
    assert "num_robots" not in cis["per_terrain_type"]["plane"]


def test_share_of_a_reference_is_paired_by_seed():
    """A student's survival as a share of its teacher's, seed by seed: hand-computed."""

    def ev(per_seed: list[float], robots: int = 4) -> dict:
        mean = sum(per_seed) / len(per_seed)
        per_type = {"plane": {"num_robots": robots, "survival_time_s": mean}}
        return {
            "seeds": [1, 2],
            "policy": {"survival_time_s": mean, "per_terrain_type": per_type},
            "policy_per_seed": [{"survival_time_s": s} for s in per_seed],
        }

    share, half, paired = paired_share(ev([40.0, 90.0]), ev([50.0, 100.0]))
    # ratios 0.8 and 0.9: mean 0.85, half-width t(1) 12.706 x stdev 0.0707 / sqrt 2 = 0.635
    assert paired and share == pytest.approx(0.85) and half == pytest.approx(12.706 * 0.05)
    share, half, paired = paired_share(ev([40.0, 90.0], robots=5), ev([50.0, 100.0]))
    assert not paired and share == pytest.approx(65.0 / 75.0) and half is None  # other worlds: means only
    one = {"seeds": [1], "policy": {"survival_time_s": 30.0, "per_terrain_type": {"plane": {"num_robots": 4}}}}
    assert paired_share(one, {**one, "policy": {**one["policy"], "survival_time_s": 40.0}}) == (0.75, None, True)


class ScriptedEnv:
    """Two robots on 8 m tiles with scripted velocities, heights and positions; robot 1 falls at step 3.

    Robot 0: command (0.5, 0, 0), velocity (0.3, 0.4, 0), yaw rate 0.1, height target + 0.02 m,
    walking out along x at 1 m per step (steps 1..5 at x = 1..5: inside the terrain part, |x| <= 3.5,
    for x <= 3; on the platform, |x| <= 1, at x = 1; out past the 2 m promotion distance from x = 3).
    Robot 1: like robot 0 but its height is target - 0.04 m, and it is done at step 3 (counted on
    steps 1, 2).
    """

    def __init__(self) -> None:
        self.num_envs, self.device, self.dt, self.t = 2, torch.device("cpu"), 0.02, 0
        terrain = SimpleNamespace(kind="curriculum", tile_size_m=8.0, platform_half_m=1.0, promote_threshold_m=2.0)
        self.cfg = SimpleNamespace(rewards=SimpleNamespace(params=SimpleNamespace(base_height_target_m=0.6)))
        self.cfg.terrain = terrain
        self.commands = torch.tensor([[0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])
        self.terrain = SimpleNamespace(
            num_types=2, type_names=("plane", "rough"), terrain_type=lambda: torch.tensor([0, 1])
        )

    def get_observations(self) -> torch.Tensor:
        return torch.zeros(2, 1)

    def step(self, actions: torch.Tensor):
        self.t += 1
        self.base_lin_vel_b = torch.tensor([[0.3, 0.4, 0.0], [0.3, 0.4, 0.0]])
        self.base_ang_vel_b = torch.tensor([[0.0, 0.0, 0.1], [0.0, 0.0, 0.1]])
        self.base_height = torch.tensor([0.62, 0.56])
        self.base_pos_w = torch.tensor([[float(self.t), 0.0, 0.6], [float(self.t), 0.0, 0.6]])
        dones = torch.tensor([False, self.t == 3])
        causes = {"tilt": dones.clone(), "low_base": torch.tensor([False, self.t in (2, 3)])}
        return torch.zeros(2, 1), torch.zeros(2), dones, {"termination_causes": causes}


class _Still:
    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.zeros(2, 6)

    def reset(self, dones: torch.Tensor) -> None:
        pass


def test_metrics_of_a_scripted_robot_that_falls_at_a_known_time():
    out = rollout_metrics(ScriptedEnv(), _Still(), duration_s=5 * 0.02)
    # |(0.5, 0) - (0.3, 0.4)| = sqrt(0.04 + 0.16) for both robots on every counted step
    assert out["lin_vel_error_m_s"] == pytest.approx(math.sqrt(0.2))
    assert out["yaw_rate_error_rad_s"] == pytest.approx(0.1)
    plane, rough = out["per_terrain_type"]["plane"], out["per_terrain_type"]["rough"]
    assert plane["base_height_error_m"] == pytest.approx(0.02) and rough["base_height_error_m"] == pytest.approx(0.04)
    assert plane["survival_time_s"] == pytest.approx(0.10) and rough["survival_time_s"] == pytest.approx(0.06)
    assert out["survival_time_s"] == pytest.approx(0.08) and out["survival_fraction"] == 0.5
    # robot 1 falls by tilt and low base at step 3 (low base at step 2 is no fall); robot 0 never falls
    assert out["fell_by_tilt"] == 0.5 and out["fell_by_low_base"] == 0.5
    assert rough["fell_by_tilt"] == 1.0 and plane["fell_by_tilt"] == 0.0
    # alive robot-time: robot 0 steps x = 1..5, robot 1 steps x = 1, 2; inside |x| <= 3.5: 3 + 2 of 7
    assert out["on_terrain_fraction"] == pytest.approx(5 / 7) and out["on_platform_fraction"] == pytest.approx(2 / 7)
    assert plane["on_terrain_fraction"] == pytest.approx(3 / 5) and rough["on_terrain_fraction"] == 1.0
    # robot 0 is past x = 2 alive from step 3; robot 1 is at x = 3 only at its fall, which is not counted
    assert out["walked_out_fraction"] == 0.5
    assert plane["walked_out_fraction"] == 1.0 and rough["walked_out_fraction"] == 0.0


class _AllFallAtStep3(ScriptedEnv):
    """ScriptedEnv in which robot 0 is done at step 3 too."""

    def step(self, actions: torch.Tensor):
        obs, rew, dones, extras = super().step(actions)
        return obs, rew, dones | (self.t == 3), extras


def test_rollout_stops_once_every_robot_has_fallen():
    env = _AllFallAtStep3()
    out = rollout_metrics(env, _Still(), duration_s=100.0)  # 5000 steps asked for
    assert env.t == 3  # no step after the last fall
    assert out["survival_time_s"] == pytest.approx(0.06) and out["survival_fraction"] == 0.0
    assert out["lin_vel_error_m_s"] == pytest.approx(math.sqrt(0.2))  # the two counted steps of each robot


def test_protocol_defaults_and_bad_values():
    paper = resolved(EvalCfg("x", protocol="paper"))
    assert (paper.num_envs, paper.duration_s) == (128, 100.0)
    assert resolved(EvalCfg("x")).num_seeds == 1 and resolved(EvalCfg("x", protocol="paper")).num_seeds == 3
    with pytest.raises(ValueError, match="unknown --protocol 'papr'; expected one of"):
        resolved(EvalCfg("x", protocol="papr"))
    with pytest.raises(ValueError, match="num_seeds must be an integer in"):
        resolved(EvalCfg("x", num_seeds=0))
    with pytest.raises(ValueError, match="--terrain-level 3 is for the tile protocol"):
        resolved(EvalCfg("x", protocol="paper", terrain_level=3))
    with pytest.raises(ValueError, match="--robots-from 'y.pt' sets the paper protocol's robots per type"):
        resolved(EvalCfg("x", protocol="tile", robots_from="y.pt"))


def test_eval_keeps_or_drops_the_trained_depth_artifacts():
    base = EnvCfg()
    base.terrain.kind = "curriculum"
    base.depth_camera.artifacts = copy.deepcopy(D435I)
    kept = eval_env_cfg(copy.deepcopy(base), EvalCfg("x", protocol="paper"))
    assert kept.depth_camera.artifacts == D435I
    clean = eval_env_cfg(copy.deepcopy(base), EvalCfg("x", protocol="paper", depth_artifacts=False))
    assert not clean.depth_camera.artifacts.enabled
    assert clean.depth_camera.noise_std_m == base.depth_camera.noise_std_m  # the camera's own noise stays
    never_blank = eval_env_cfg(copy.deepcopy(base), EvalCfg("x", protocol="paper", blank_stretches=False))
    assert never_blank.depth_camera.artifacts.blank_frame_prob == 0.0
    assert never_blank.depth_camera.artifacts == dataclasses.replace(D435I, blank_frame_prob=0.0)
    assert D435I.blank_frame_prob > 0  # the recipe's own set is left as it was


def test_eval_keeps_or_overrides_the_trained_friction_law():
    base = EnvCfg()
    base.randomization.friction_combine = "average"
    assert eval_env_cfg(copy.deepcopy(base), EvalCfg("x")).randomization.friction_combine == "average"
    override = eval_env_cfg(copy.deepcopy(base), EvalCfg("x", friction_combine="sampled"))
    assert override.randomization.friction_combine == "sampled"


@pytest.fixture(scope="module")
def terrain_checkpoint(tmp_path_factory):
    cfg = preset("smoke")
    cfg.env.terrain.kind = "curriculum"
    cfg.env.terrain.num_levels, cfg.env.terrain.num_cols = 2, 7
    cfg.env.nthread, cfg.max_iterations = 1, 1
    t = Trainer(cfg, run_dir=tmp_path_factory.mktemp("paper_eval"))
    path = str(t.learn())
    t.close()
    return path


@pytest.mark.slow  # the paper protocol's worlds, two seeds
def test_paper_protocol_end_to_end_with_two_seeds(terrain_checkpoint):
    out = evaluate(EvalCfg(terrain_checkpoint, protocol="paper", num_envs=14, duration_s=0.1, num_seeds=2))
    assert out["protocol"] == "paper" and out["seeds"] == [1, 2]
    assert out["robot_counts"] == robot_counts(TerrainCfg().proportions, 14)
    assert out["eval_terrain"]["tile_size_m"] == 48.0
    types = out["policy"]["per_terrain_type"]
    assert {k: v["num_robots"] for k, v in types.items()} == {k: 2 * c for k, c in out["robot_counts"].items() if c}
    assert len(out["policy_per_seed"]) == 2 and len(out["zero_action_per_seed"]) == 2
    assert out["policy"]["on_terrain_fraction"] == 1.0  # 0.1 s: every robot is still near its centre
    assert set(out["policy_ci95"]) >= {"lin_vel_error_m_s", "survival_time_s"}


def test_paper_protocol_takes_its_robots_per_type_from_another_checkpoint(terrain_checkpoint, tmp_path):
    data = torch.load(terrain_checkpoint, weights_only=False)
    data["train_cfg"]["env"]["terrain"]["proportions"] = {"plane": 1.0, "stairs_up": 2.0, "stairs_down": 0.0}
    other = tmp_path / "model_other.pt"
    torch.save(data, other)
    out = evaluate(
        EvalCfg(terrain_checkpoint, protocol="paper", num_envs=6, duration_s=0.1, num_seeds=1, robots_from=str(other))
    )
    assert out["robots_from"] == str(other)
    assert out["robot_counts"] == {"plane": 2, "stairs_up": 4}  # 6 robots split 1 : 2, stairs down has no share
    assert out["eval_terrain"]["proportions"] == {"plane": 1.0, "stairs_up": 1.0}  # one column per type
    assert {k: v["num_robots"] for k, v in out["policy"]["per_terrain_type"].items()} == {"plane": 2, "stairs_up": 4}
    assert out["terrain"]["proportions"] == TerrainCfg().proportions  # the evaluated checkpoint's training mix
