import numpy as np
import pytest
import torch

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.robots.p1 import load_robot_spec
from vmts.sim import MujocoCpuSim, build_scene
from vmts.terrain import FlatTerrain, TerrainCfg, TileTerrain


def _sim(n=2):
    return MujocoCpuSim(build_scene(FlatTerrain()), n, decimation=4, nthread=1)


def _drop(sim, ids=None):
    n = sim.num_envs
    qpos = torch.tensor([[0, 0, 0.7, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0.0]] * n)
    sim.set_root_and_joints(torch.arange(n), qpos, torch.zeros(n, 12))


def test_per_env_mass_takes_effect():
    sim = _sim()
    _drop(sim)
    sim.set_physical_params([1], np.array([2.0]), np.zeros((1, 3)), np.array([1.0]), np.ones(1), np.ones(1))
    force = torch.zeros(2)
    for i in range(15):
        s = sim.step(torch.zeros(2, 6))
        if i >= 7:  # landed (dropped from 6 cm), still upright
            force += s.foot_force.sum(dim=1) / 8
    assert sim.models[1].body_mass[1] == sim.models[0].body_mass[1] + 2.0
    # the ground carries (part of, the robot is still settling) the extra 19.6 N
    assert force[1] - force[0] > 5.0
    sim.close()


def test_per_env_gains_take_effect():
    sim = _sim()
    _drop(sim)
    sim.set_physical_params([0, 1], np.zeros(2), np.zeros((2, 3)), np.ones(2), np.array([1.0, 1.2]), np.ones(2))
    s = sim.step(torch.full((2, 6), 0.3))
    np.testing.assert_allclose(sim.models[1].actuator_gainprm[:, 0], 48.0)
    # first substeps: same state, torque = kp (target - q) -> ratio 1.2
    assert not torch.allclose(s.joint_torque[0], s.joint_torque[1])
    sim.close()


def test_explicit_pd_robots_step_with_euler_as_mujoco_does():
    import mujoco

    sim = _sim()
    qpos = torch.tensor([[0, 0, 0.7, 1, 0, 0, 0, 0.1, -0.2, 0.3, 0, 0.2, -0.3]] * 2)
    qvel = torch.zeros(2, 12)
    qvel[:, 6:] = torch.tensor([2.0, -3.0, 4.0, -2.0, 3.0, -4.0])  # fast joints: the damping's part is large
    sim.set_root_and_joints(torch.arange(2), qpos, qvel)
    ones = np.ones(2)
    sim.set_physical_params([0, 1], np.zeros(2), np.zeros((2, 3)), ones, ones, ones, np.array([False, True]))
    integrators = [int(m.opt.integrator) for m in sim.models]
    assert integrators == [int(sim.model.opt.integrator), mujoco.mjtIntegrator.mjINT_EULER]
    target = torch.full((2, 6), 0.3)
    s = sim.step(target)
    for env, integrator in ((0, mujoco.mjtIntegrator.mjINT_IMPLICITFAST), (1, mujoco.mjtIntegrator.mjINT_EULER)):
        model = sim.model.__copy__()
        model.opt.integrator = integrator
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos[env].numpy(), qvel[env].numpy(), 0.3
        for _ in range(sim.decimation):
            mujoco.mj_step(model, data)
        np.testing.assert_allclose(s.qvel[env].numpy(), data.qvel, atol=1e-4)
    assert (s.qvel[0, 6:] - s.qvel[1, 6:]).abs().max() > 1e-3  # the two laws differ
    sim.set_physical_params([1], np.zeros(1), np.zeros((1, 3)), np.ones(1), np.ones(1), np.ones(1))
    assert int(sim.models[1].opt.integrator) == int(sim.model.opt.integrator)  # None: back to the model's
    sim.close()


def test_friction_takes_effect():
    sim = _sim()
    qpos = torch.tensor([[0, 0, 0.66, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0.0]] * 2)
    qvel = torch.zeros(2, 12)
    qvel[:, 0] = 1.5  # sliding start
    sim.set_root_and_joints(torch.arange(2), qpos, qvel)
    sim.set_physical_params([0, 1], np.zeros(2), np.zeros((2, 3)), np.array([0.05, 1.5]), np.ones(2), np.ones(2))
    for _ in range(10):
        s = sim.step(torch.zeros(2, 6))
    assert sim.models[0].geom_friction[0, 0] == 0.05
    assert not torch.allclose(s.qpos[0, :2], s.qpos[1, :2], atol=1e-3)
    sim.close()


def test_delay_keeps_previous_targets():
    sim = _sim(1)
    _drop(sim)
    sim.step(torch.zeros(1, 6))
    sim.step(torch.ones(1, 6), delay_substeps=torch.tensor([3]))
    np.testing.assert_allclose(sim._ctrl[0, :3], 0.0)
    np.testing.assert_allclose(sim._ctrl[0, 3], 1.0)
    sim.close()


def _rollout(seed):
    cfg = EnvCfg(num_envs=3, nthread=2, seed=seed)
    env = LocomotionEnv(cfg)
    g = torch.Generator().manual_seed(0)
    traj = []
    for _ in range(30):
        obs, rew, done, _ = env.step(torch.randn(3, 6, generator=g) * 0.5)
        traj.append(torch.cat([obs["critic"].flatten(), rew]))
    env.close()
    return torch.stack(traj)


def test_same_seed_same_trajectory():
    a, b, c = _rollout(5), _rollout(5), _rollout(6)
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert not torch.allclose(a, c)


def test_set_world_copies_the_world_and_keeps_each_envs_physics():
    """Envs moving between worlds get that world's geometry (in place) and keep their own parameters."""

    def ground_at(z):
        spec = load_robot_spec("p1")
        FlatTerrain().add_to_spec(spec)
        spec.worldbody.geoms[0].pos = [0.0, 0.0, z]
        return spec.compile()

    flat, low = ground_at(0.0), ground_at(-0.25)
    sim = MujocoCpuSim(flat, 2, decimation=4, nthread=1)
    sim.set_worlds([flat, low])
    assert "geom_pos" in sim._world_arrays[0] and "body_mass" not in sim._world_arrays[0]
    sim.set_world([0, 1], [0, 0])  # first entry: a copy of the world
    sim.set_physical_params([0, 1], np.array([1.0, 3.0]), np.zeros((2, 3)), np.ones(2), np.ones(2), np.ones(2))
    own = sim.models[0]
    sim.set_world([0], [1])  # same layout: in place
    assert sim.models[0] is own and own.geom_pos[0, 2] == -0.25 and sim.models[1].geom_pos[0, 2] == 0.0
    assert own.body_mass[1] == flat.body_mass[1] + 1.0 and sim.models[1].body_mass[1] == flat.body_mass[1] + 3.0
    _drop(sim)
    for _ in range(30):
        s = sim.step(torch.zeros(2, 6))
    assert s.qpos[0, 2] < s.qpos[1, 2] - 0.2  # env 0 fell onto the lower ground
    sim.set_world([0], [0])
    assert own.geom_pos[0, 2] == 0.0 and low.geom_pos[0, 2] == -0.25  # the registered world is untouched
    with pytest.raises(ValueError, match="world id 2 is not one of the 2 registered worlds"):
        sim.set_world([0], [2])
    sim.close()


def test_worlds_of_other_layouts_step_in_runs_like_alone():
    """Envs in worlds of different layouts (a tile with boxes, flat ground) step as each would alone."""
    flat = build_scene(FlatTerrain())
    tiles = TileTerrain(TerrainCfg(kind="curriculum", num_levels=1, num_cols=1), 1, "cpu", torch.Generator())
    tile = build_scene(tiles)
    assert tile.ngeom != flat.ngeom
    mixed = MujocoCpuSim(flat, 3, decimation=4, nthread=2)
    mixed.set_worlds([flat, tile])
    mixed.set_world([0, 1, 2], [0, 1, 1])
    assert mixed._runs == [(0, 1, 0), (1, 3, 1)]
    alone = [MujocoCpuSim(m, 1, decimation=4, nthread=1) for m in (flat, tile)]
    for sim in (mixed, *alone):
        _drop(sim)
    for _ in range(5):
        s = mixed.step(torch.full((3, 6), 0.1))
        a = [sim.step(torch.full((1, 6), 0.1)) for sim in alone]
    torch.testing.assert_close(s.qpos[0], a[0].qpos[0])
    torch.testing.assert_close(s.qpos[1], a[1].qpos[0])
    with pytest.raises(ValueError, match="world 0 has another robot"):
        mixed.set_worlds([_other_robot()])
    for sim in (mixed, *alone):
        sim.close()


def _other_robot():
    spec = load_robot_spec("p1")
    FlatTerrain().add_to_spec(spec)
    spec.worldbody.add_body(name="extra").add_freejoint()
    spec.body("extra").add_geom(size=[0.05, 0, 0])
    return spec.compile()


def test_cpu_backend_implements_the_backend_protocol():
    from vmts.sim import PhysicsBackend

    sim = _sim(2)
    assert isinstance(sim, PhysicsBackend)
    data = sim.data_of(1)
    assert sim.model_of(1).nq == data.qpos.shape[0]
    sim.close()


def test_the_actuator_draw_leaves_the_other_parameters_as_they_were():
    from vmts.envs.config import RandomizationCfg
    from vmts.envs.randomization import sample_physics

    def draw(p):
        g = torch.Generator().manual_seed(3)
        return sample_physics(RandomizationCfg(explicit_pd_prob=p), 4000, 0.005, g, torch.device("cpu"))

    off, on = draw(0.0), draw(0.3)
    assert not off.explicit_pd.any()
    assert 0.27 < on.explicit_pd.float().mean().item() < 0.33
    for name in ("payload_kg", "com_shift_m", "friction", "kp_factor", "kd_factor", "delay_substeps"):
        assert torch.equal(getattr(off, name), getattr(on, name)), name
    assert on.as_observation().shape == (4000, 8)  # the teachers' privileged layout


def test_the_averaged_friction_is_the_mean_with_the_ground_and_changes_no_other_draw():
    from vmts.envs.config import RandomizationCfg
    from vmts.envs.randomization import sample_physics

    def draw(**kw):
        g = torch.Generator().manual_seed(5)
        return sample_physics(RandomizationCfg(**kw), 2000, 0.005, g, torch.device("cpu"))

    drawn, averaged = draw(), draw(friction_combine="average")
    # the paper's 0.2-1.6 on the robot against Isaac Gym's ground of 1.0: (0.2 + 1) / 2 = 0.6 to (1.6 + 1) / 2 = 1.3
    assert torch.allclose(averaged.friction, (drawn.friction + 1.0) / 2)
    assert averaged.friction.min().item() >= 0.6 and averaged.friction.max().item() <= 1.3
    assert (drawn.friction < 0.58).float().mean().item() > 0.25  # below tan(30 deg): cannot stand on 30 deg
    assert torch.allclose(draw(friction_combine="average", ground_friction=0.4).friction, (drawn.friction + 0.4) / 2)
    for name in ("payload_kg", "com_shift_m", "kp_factor", "kd_factor", "delay_substeps", "explicit_pd"):
        assert torch.equal(getattr(drawn, name), getattr(averaged, name)), name
    assert torch.equal(averaged.as_observation()[:, 4], averaged.friction)  # the teacher sees the contact's
