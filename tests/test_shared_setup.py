"""The training setup every method shares: curriculum rule, base height, spawns, sim dt, RNG streams."""

import math

import pytest
import torch

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.envs.commands import heading_yaw_rate, ideal_tracker_episodes
from vmts.envs.config import CommandsCfg
from vmts.envs.rng import RngStreams, stream_seed
from vmts.envs.terminations import base_height_over_ground
from vmts.robots.p1 import FOOT_NAMES, FOOT_RADIUS_M
from vmts.sensors.height_map import HeightMapCfg, grid_points, scan_points_w
from vmts.terrain import TERRAIN_TYPES, TerrainCfg, TileTerrain, validate_terrain_cfg
from vmts.terrain.curriculum import command_progress, credited_progress, update_levels


def _ideal_tracker_episodes(num: int, heading: bool, seed: int = 0, speed_factor: float = 1.0):
    """Robots that track their commands (body velocity = speed_factor x command, yaw rate = command) for 20 s."""
    g = torch.Generator().manual_seed(seed)
    return ideal_tracker_episodes(CommandsCfg(heading_command=heading), num, g, speed_factor=speed_factor)


def _rule(levels, distance, progress, asked, survived=None, promote_m=2.0, tracking=0.75):
    """The curriculum rule with 10 levels (every robot lived its episode unless ``survived`` says)."""
    lived = torch.ones(len(levels), dtype=torch.bool) if survived is None else survived
    return update_levels(levels, distance, progress, asked, lived, 10, promote_m, tracking)


@pytest.mark.parametrize("heading", [True, False])
def test_ideal_tracker_is_never_demoted_and_promoted_out_of_the_centre(heading):
    distance, progress, asked = _ideal_tracker_episodes(4000, heading)
    torch.testing.assert_close(progress, asked, rtol=1e-4, atol=1e-4)  # exact tracking = full progress
    new = _rule(torch.full((4000,), 4), distance, progress, asked)
    assert (new >= 4).all()  # never demoted
    assert torch.equal(new == 5, distance > 2.0)  # promoted exactly when the command carried it past 2 m
    if heading:  # heading commands walk (nearly) straight: most commands carry the robot off the centre
        assert (new == 5).float().mean() > 0.7


def test_promote_distance_option_moves_the_promotion_threshold():
    distance, progress, asked = _ideal_tracker_episodes(4000, heading=True)
    levels = torch.full((4000,), 4)
    new = _rule(levels, distance, progress, asked, promote_m=3.0)
    assert (new >= 4).all()  # still never demoted
    assert torch.equal(new == 5, distance > 3.0)  # promoted exactly past 3 m
    assert (new == 5).sum() < (_rule(levels, distance, progress, asked) == 5).sum()
    # hand case: 2.5 m from the spawn and credited 2.5 m of 3 m: promoted at 2 m, kept at 3 m
    one = [torch.tensor([v]) for v in (4, 2.5, 2.5, 3.0)]
    assert _rule(*one).item() == 5
    assert _rule(*one, promote_m=3.0).item() == 4
    assert TerrainCfg().promote_threshold_m == 2.0  # twice the platform's half-width
    assert TerrainCfg(promote_distance_m=3.0).promote_threshold_m == 3.0


@pytest.mark.parametrize("bad", [0.0, -1.0, 4.5, "3"])
def test_promote_distance_out_of_range_is_refused(bad):
    with pytest.raises(ValueError, match="promote_distance_m"):
        validate_terrain_cfg(TerrainCfg(promote_distance_m=bad))


def test_overshooting_or_drifting_robot_is_not_promoted_for_it():
    # twice the commanded speed: twice as far from the spawn, but only the commanded distance is credited
    distance, progress, asked = _ideal_tracker_episodes(4000, heading=True, speed_factor=2.0)
    torch.testing.assert_close(progress, asked, rtol=1e-4, atol=1e-4)
    new = _rule(torch.full((4000,), 4), distance, progress, asked)
    overshot_only = (distance > 2.0) & (asked <= 2.0)
    assert overshot_only.sum() > 20  # the case exists in the sampler's commands
    assert (new[overshot_only] == 4).all()  # left the centre, but only by walking faster than asked
    # a robot walking 6 m sideways of a forward command (or with no command) is credited nothing
    credit = credited_progress(
        torch.tensor([[0.0, 6.0], [6.0, 0.0]]), torch.zeros(2), torch.tensor([[0.5, 0.0], [0.0, 0.0]]), 20.0
    )
    torch.testing.assert_close(credit, torch.tensor([0.0, 0.0]))
    new = _rule(torch.tensor([4, 4]), torch.tensor([6.0, 6.0]), credit, torch.tensor([10.0, 0.0]))
    assert new.tolist() == [3, 4]  # sideways drift: no progress, demoted; no command: stays


def test_credited_progress_hand_values():
    # command 0.5 m/s along +x, dt 0.02 s: cap 0.01 m; steps of 0.03 (overshoot), 0.004, -0.01 (backwards)
    credit = credited_progress(
        torch.tensor([[0.03, 0.0], [0.004, 0.02], [-0.01, 0.0]]), torch.zeros(3), torch.tensor([[0.5, 0.0]] * 3), 0.02
    )
    torch.testing.assert_close(credit, torch.tensor([0.01, 0.004, -0.01]))


def test_stalled_or_fallen_robot_is_demoted():
    # walked 0.5 m of the 8 m the command asked for (an early fall counts the remaining time as asked)
    new = _rule(torch.tensor([4]), torch.tensor([0.5]), torch.tensor([0.5]), torch.tensor([8.0]))
    assert new.tolist() == [3]
    # walked 3 m well (credited 3 of 4 m asked) and then fell: not promoted, not demoted
    fell = _rule(
        torch.tensor([4]), torch.tensor([3.0]), torch.tensor([3.0]), torch.tensor([4.0]), torch.tensor([False])
    )
    assert fell.tolist() == [4]


def test_command_progress_hand_values():
    # yaw 90 deg, command +x in the body frame = +y in the world: a step of (0.3, 0.4) progresses 0.4
    p = command_progress(
        torch.tensor([[0.3, 0.4], [1.0, 0.0]]), torch.tensor([math.pi / 2, 0.0]), torch.tensor([[0.5, 0.0], [0.0, 0.0]])
    )
    torch.testing.assert_close(p, torch.tensor([0.4, 0.0]))


def test_heading_yaw_rate_clips_to_the_yaw_range():
    cfg = CommandsCfg()
    rate = heading_yaw_rate(cfg, torch.tensor([0.4, 3.0, -3.0, 3.1]), torch.tensor([0.0, 0.0, 0.0, -3.1]))
    # 0.5 x 0.4 = 0.2; errors of +-3 rad clip at +-0.5 rad/s; 3.1 - (-3.1) wraps to -0.083 rad
    torch.testing.assert_close(rate, torch.tensor([0.2, 0.5, -0.5, 0.5 * (6.2 - 2 * math.pi)]))


def test_base_height_is_smooth_across_a_stair_edge():
    cfg = TerrainCfg(kind="curriculum", proportions={"stairs_down": 1.0}, num_cols=1, max_init_level=0)
    terrain = TileTerrain(cfg, 1, "cpu", torch.Generator().manual_seed(0))
    terrain.levels[:] = cfg.num_levels - 1
    st = cfg.types.stairs_down
    h = st.step_min_m + (st.step_max_m - st.step_min_m) * cfg.difficulty(cfg.num_levels - 1)
    n = int((cfg.tile_size_m / 2 - 0.5 - cfg.platform_half_m) // st.step_width_m)
    pts = grid_points(HeightMapCfg())
    quat = torch.tensor([[1.0, 0.0, 0.0, 0.0]])

    def heights(x: float) -> tuple[float, float]:
        base = torch.tensor([[x, 0.0, 1.0]])
        ground = terrain.height(scan_points_w(base, quat, pts))
        return float(base_height_over_ground(base[:, 2], ground)), 1.0 - float(terrain.height(base[:, None, :2])[0, 0])

    # The top slab ends at x = 1.0 (the platform), the next at 1.3, the next at 1.6. At x = 0.95 the
    # 11 columns of the scan (x - 0.5 .. x + 0.5) are 6 on the top slab, 3 one riser lower, 2 two lower.
    mean_h, point_h = heights(0.95)
    assert mean_h == pytest.approx(1.0 - (6 * n * h + 3 * (n - 1) * h + 2 * (n - 2) * h) / 11, abs=1e-5)
    assert point_h == pytest.approx(1.0 - n * h, abs=1e-5)
    after_mean, after_point = heights(1.05)  # 10 cm further: the point under the base drops a whole riser
    assert after_point - point_h == pytest.approx(h, abs=1e-5)
    # two of the 11 columns each stepped one riser down: the mean moves 2h/11, not h
    assert after_mean - mean_h == pytest.approx(2 * h / 11, abs=1e-5)


def test_no_foot_starts_inside_the_ground_at_the_top_level_of_every_type():
    cfg = EnvCfg(num_envs=40, nthread=1, seed=5)
    cfg.terrain.kind = "curriculum"
    env = LocomotionEnv(cfg)
    try:
        sites = [env.sim.model.site(f).id for f in FOOT_NAMES]
        seen = set()
        worst = math.inf
        for _ in range(3):
            env.place_on_level(cfg.terrain.num_levels - 1)
            for i in range(cfg.num_envs):
                data = env.sim.data_of(i)
                feet = torch.tensor(data.site_xpos[sites], dtype=torch.float32)
                ground = env.terrain.height(feet[None, :, :2], torch.tensor([i]))[0]
                worst = min(worst, float((feet[:, 2] - FOOT_RADIUS_M - ground).min()))
                assert all(data.contact.dist[k] > -1e-4 for k in range(data.ncon)), f"env {i} starts penetrating"
                seen.add(TERRAIN_TYPES[int(env.terrain.terrain_type()[i])])
        assert seen == set(TERRAIN_TYPES)
        assert worst >= 0.0, f"a foot starts {-worst:.4f} m inside the ground"
    finally:
        env.close()


def test_sim_dt_reaches_mujoco():
    cfg = EnvCfg(num_envs=2, nthread=1, sim_dt_s=0.0025)
    cfg.randomization.step_delay_s = (0.0, 0.0075)  # latency stays below one (now 10 ms) policy step
    env = LocomotionEnv(cfg)
    try:
        assert env.sim.model.opt.timestep == 0.0025 and all(
            env.sim.model_of(i).opt.timestep == 0.0025 for i in range(env.num_envs)
        )
        t0 = env.sim.data_of(0).time
        env.step(torch.zeros(2, 6))
        assert env.sim.data_of(0).time - t0 == pytest.approx(4 * 0.0025)  # decimation x sim dt
        assert env.dt == pytest.approx(0.01)
    finally:
        env.close()
    cfg.terrain.kind = "curriculum"
    cfg.terrain.num_levels, cfg.terrain.num_cols = 2, 7
    env = LocomotionEnv(cfg)
    try:
        assert all(env.sim.model_of(i).opt.timestep == 0.0025 for i in range(env.num_envs))
    finally:
        env.close()


def test_streams_are_seeded_per_concern():
    a, b = RngStreams.from_seed(3), RngStreams.from_seed(3)
    assert torch.equal(torch.rand(5, generator=a.physics), torch.rand(5, generator=b.physics))
    assert stream_seed(3, "physics") != stream_seed(3, "commands") != stream_seed(4, "commands")


def _physics_trace(camera: bool, extra_observations: bool) -> list[torch.Tensor]:
    cfg = EnvCfg(num_envs=4, nthread=1, seed=11)
    cfg.depth_camera.enabled = camera
    cfg.depth_camera.width, cfg.depth_camera.height = 16, 10
    env = LocomotionEnv(cfg)
    trace = []
    try:
        for _ in range(60):  # zero actions: robots fall and are reset (new physics and command draws)
            env.step(torch.zeros(4, 6))
            if extra_observations:
                env.get_observations()
            trace += [env.qpos.clone(), env.privileged_params.clone(), env.commands.clone(), env.heading.clone()]
    finally:
        env.close()
    return trace


def test_camera_and_observations_leave_physics_and_commands_unchanged():
    ref = _physics_trace(camera=False, extra_observations=False)
    for other in (_physics_trace(camera=True, extra_observations=False), _physics_trace(False, True)):
        for x, y in zip(ref, other, strict=True):
            assert torch.equal(x, y)
