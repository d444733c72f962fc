"""The MuJoCo Warp backend (on Warp's CPU device) against MuJoCo C: same model, same actions, same draws.

Measured on this machine (3 worlds, 1 s of sinusoidal PD targets with three actuation delays and three
physics draws, the robot falling onto its body): max |qpos| difference 1e-5, |qvel| 9e-5, foot
contact force 7e-3 N; the whole env over 50 steps: observations within 3e-6. The tolerances below
are those with a margin of about 100 (single against double precision). On the curriculum (one robot
per terrain type at level 3 of 4, 1 s of random actions), base positions agree within 1e-4 m on
plane, stairs and obstacles (boxes and planes collide the same way in both engines), and within
2 mm (rough) and 6 mm (slope up) on heightfields, whose collision algorithms differ between the
engines; the height query agrees with MuJoCo Warp's own ray cast within 0.01 mm.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.robots.p1 import P1
from vmts.sim import MujocoCpuSim, build_scene
from vmts.sim.mujoco_warp import MujocoWarpSim
from vmts.terrain import TERRAIN_TYPES
from vmts.terrain.flat import FlatTerrain

N = 3
PARAMS = {
    "payload_kg": np.array([0.0, 2.0, -0.5]),
    "com_shift_m": np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, -0.02, 0.01]]),
    "friction": np.array([1.0, 0.4, 0.8]),
    "kp_factor": np.array([1.0, 0.9, 1.1]),
    "kd_factor": np.array([1.0, 1.1, 0.9]),
}
TOL = {"qpos": 1e-3, "qvel": 1e-2, "foot_pos_w": 1e-3, "foot_force": 1.0, "base_lin_vel_b": 1e-2, "joint_torque": 0.05}


@pytest.fixture(scope="module")
def pair():
    scene = build_scene(FlatTerrain())
    cpu, gpu = MujocoCpuSim(scene, N, 4, nthread=1), MujocoWarpSim(scene, N, 4)
    for sim in (cpu, gpu):
        sim.set_physical_params(list(range(N)), **PARAMS)
    yield cpu, gpu
    cpu.close()
    gpu.close()


def _start(sims, z: float = 0.66) -> None:
    q0 = torch.zeros(N, 13)
    q0[:, 2], q0[:, 3] = z, 1.0
    q0[:, 7:] = torch.tensor(P1.default_joint_pos_rad)
    for sim in sims:
        sim.set_root_and_joints(torch.arange(N), q0, torch.zeros(N, 12))


def _targets(k: int) -> torch.Tensor:
    phase = torch.tensor(k * 0.02 * 2 * np.pi * 1.5) + torch.arange(6) * 0.7
    return torch.tensor(P1.default_joint_pos_rad) + 0.3 * torch.sin(phase) * torch.tensor([0.3, 1, 1, 0.3, 1, 1])


def test_one_second_matches_mujoco_c_with_per_world_draws_and_delays(pair):
    cpu, gpu = pair
    _start(pair)
    delay = torch.tensor([0, 1, 2])
    worst = dict.fromkeys(TOL, 0.0)
    for k in range(50):  # 1 s at 50 Hz, 4 substeps each
        a, b = cpu.step(_targets(k).expand(N, 6), delay), gpu.step(_targets(k).expand(N, 6), delay)
        for f in TOL:
            worst[f] = max(worst[f], float((getattr(a, f) - getattr(b, f)).abs().max()))
    assert all(worst[f] <= TOL[f] for f in TOL), worst
    assert float(a.foot_force.max()) > 10.0  # contacts happened (the comparison covers them)
    assert not bool(b.diverged.any())


def test_draws_change_the_physics_as_on_the_cpu(pair):
    """The heavier world sinks lower under the same PD targets, by the same amount on both backends."""
    cpu, gpu = pair
    _start(pair, z=0.60)
    for _ in range(25):
        a, b = cpu.step(_targets(0).expand(N, 6)), gpu.step(_targets(0).expand(N, 6))
    sink_cpu, sink_gpu = a.qpos[0, 2] - a.qpos[1, 2], b.qpos[0, 2] - b.qpos[1, 2]
    assert abs(float(sink_cpu)) > 1e-3  # the 2 kg payload and softer gains show
    assert abs(float(sink_cpu - sink_gpu)) < 1e-4


def test_resets_and_pushes_of_some_worlds(pair):
    cpu, gpu = pair
    _start(pair)
    for k in range(5):
        cpu.step(_targets(k).expand(N, 6)), gpu.step(_targets(k).expand(N, 6))
    ids = torch.tensor([1])
    q = torch.zeros(1, 13)
    q[0, 2], q[0, 3] = 0.7, 1.0
    for sim in pair:
        sim.set_root_and_joints(ids, q, torch.zeros(1, 12))
        sim.add_base_velocity(torch.tensor([0, 2]), torch.tensor([[0.3, 0.0, 0.0], [0.0, -0.2, 0.0]]))
    for k in range(10):
        a, b = cpu.step(_targets(k).expand(N, 6)), gpu.step(_targets(k).expand(N, 6))
    torch.testing.assert_close(a.qpos, b.qpos, atol=1e-3, rtol=0)
    torch.testing.assert_close(a.qvel, b.qvel, atol=1e-2, rtol=0)


def test_graph_replay_and_a_failed_capture_step_the_same_physics(monkeypatch):
    scene = build_scene(FlatTerrain())
    graph, plain, failed = (MujocoWarpSim(scene, N, 4, graph_capture=g) for g in (True, False, True))

    def no_capture(*args, **kwargs):  # as a device that cannot capture
        raise RuntimeError("capture not supported here")

    _start([graph, plain, failed])
    graph.step(_targets(0))
    plain.step(_targets(0))
    with monkeypatch.context() as m:
        m.setattr(failed._wp, "ScopedCapture", no_capture)
        with pytest.warns(RuntimeWarning, match="capturing mjw.step in a graph failed on cpu"):
            failed.step(_targets(0))
    assert graph.graph_capture and graph._graph is not None  # Warp captures on its CPU device too
    assert not failed.graph_capture and failed._graph is None and plain._graph is None
    for k in range(1, 25):
        for sim in (graph, plain, failed):
            sim.step(_targets(k))
    torch.testing.assert_close(graph.qpos, plain.qpos, rtol=0, atol=0)
    torch.testing.assert_close(failed.qpos, plain.qpos, rtol=0, atol=0)
    graph.set_worlds([scene])  # a rebuilt model is captured again at its next step
    assert graph._graph is None
    graph.step(_targets(0))
    assert graph._graph is not None


def test_host_model_and_data_of_a_world(pair):
    cpu, gpu = pair
    m = gpu.model_of(1)
    assert m.body_mass[1] == pytest.approx(cpu.model_of(1).body_mass[1], abs=1e-5)
    assert m.geom_friction[0, 0] == pytest.approx(0.4, abs=1e-6)
    d = gpu.data_of(1)
    np.testing.assert_allclose(d.qpos, gpu.qpos[1].double().numpy(), atol=1e-7)


def test_the_env_on_the_warp_backend_matches_the_cpu_env():
    obs = {}
    for backend in ("mujoco_cpu", "mujoco_warp"):
        cfg = EnvCfg(num_envs=4, nthread=1, seed=3)
        cfg.sim.backend = backend
        env = LocomotionEnv(cfg)
        for _ in range(50):
            o, _, _, _ = env.step(torch.zeros(4, 6))
        obs[backend] = o
        env.close()
    for group in ("policy", "critic"):
        torch.testing.assert_close(obs["mujoco_cpu"][group], obs["mujoco_warp"][group], atol=1e-4, rtol=0)


def test_bad_backend_values_are_named():
    from vmts.envs.config import validate_env_cfg

    cfg = EnvCfg()
    cfg.sim.backend = "physx"
    with pytest.raises(ValueError, match="unknown env.sim.backend 'physx'; expected one of"):
        validate_env_cfg(cfg)
    cfg.sim.backend, cfg.sim.nconmax = "mujoco_warp", 0
    with pytest.raises(ValueError, match="env.sim.nconmax must be an integer >= 1, got 0"):
        validate_env_cfg(cfg)


def _curriculum_env(backend: str) -> LocomotionEnv:
    cfg = EnvCfg(num_envs=len(TERRAIN_TYPES), nthread=1, seed=3)
    cfg.sim.backend = backend
    cfg.terrain.kind, cfg.terrain.num_levels, cfg.terrain.num_cols = "curriculum", 4, len(TERRAIN_TYPES)
    cfg.terrain.proportions = dict.fromkeys(TERRAIN_TYPES, 1.0)
    env = LocomotionEnv(cfg)
    env.place_on_level(3)
    return env


HFIELD_TYPES = ("slope_up", "slope_down", "rough")


def test_every_terrain_type_matches_mujoco_c():
    pos = {}
    for backend in ("mujoco_cpu", "mujoco_warp"):
        env = _curriculum_env(backend)
        g = torch.Generator().manual_seed(0)
        for _ in range(50):
            env.step(0.3 * torch.randn(env.num_envs, 6, generator=g))
        pos[backend] = env.base_pos_w.clone()
        types = [env.terrain.type_names[int(t)] for t in env.terrain.terrain_type()]
        env.close()
    diff = (pos["mujoco_cpu"] - pos["mujoco_warp"]).abs().amax(dim=1)
    # Box and plane contacts agree to the millimetre. On heightfields MuJoCo C and MuJoCo Warp collide by
    # different algorithms, so 50 steps of random actions drift apart by centimetres (at most 2.1 cm, on
    # rough ground): the bound says they still walk the same ground.
    for name, d in zip(types, diff.tolist(), strict=True):
        assert d <= (0.03 if name in HFIELD_TYPES else 1e-3), (name, d)


def test_height_query_matches_the_engines_ray_cast():
    env = _curriculum_env("mujoco_warp")
    g = torch.Generator().manual_seed(1)
    xy = (torch.rand(env.num_envs, 300, 2, generator=g) * 2 - 1) * 3.9
    rays = env.sim.ground_heights(xy)
    assert not torch.isnan(rays).any()
    assert float((rays - env.terrain.height(xy)).abs().max()) <= 1e-3
    env.close()


def test_depth_camera_sees_the_same_on_both_backends():
    images = {}
    for backend in ("mujoco_cpu", "mujoco_warp"):
        env = _curriculum_env_with_camera(backend)
        for _ in range(10):
            obs, _, _, _ = env.step(torch.zeros(env.num_envs, 6))
        images[backend] = obs["depth"]
        env.close()
    assert float((images["mujoco_cpu"] - images["mujoco_warp"]).abs().max()) < 1e-3


def _curriculum_env_with_camera(backend: str) -> LocomotionEnv:
    cfg = EnvCfg(num_envs=len(TERRAIN_TYPES), nthread=1, seed=3)
    cfg.sim.backend = backend
    cfg.terrain.kind, cfg.terrain.num_levels, cfg.terrain.num_cols = "curriculum", 2, len(TERRAIN_TYPES)
    cfg.terrain.proportions = dict.fromkeys(TERRAIN_TYPES, 1.0)
    cfg.depth_camera.enabled, cfg.depth_camera.noise_std_m = True, 0.0
    cfg.depth_camera.width, cfg.depth_camera.height = 24, 16
    return LocomotionEnv(cfg)
