"""The MuJoCo Warp backend, its captured graph and the depth camera on the device under test (marker ``cuda``).

``pytest -m cuda`` runs them on CUDA, and skips them where there is none. ``VMTS_TEST_DEVICE=cpu`` runs
the same tests on Warp's CPU device: that is the GPU kit's rehearsal (``benchmarks/gpu/run.sh
--cpu-device``), so they cannot rot on machines without a GPU. Each compares the device with a
reference that does not run on it: MuJoCo C for the physics, plain kernel launches for the graph,
``mujoco.mj_ray`` on the host for the depth image. Torch's random streams differ between devices, so
the physics test sets every draw (physics parameters, delays, poses) on both envs itself.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch
from depth_reference import mj_ray_depth

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.robots.p1 import P1
from vmts.sim import build_scene
from vmts.sim.mujoco_warp import MujocoWarpSim
from vmts.terrain import TERRAIN_TYPES
from vmts.terrain.flat import FlatTerrain

DEVICE = os.environ.get("VMTS_TEST_DEVICE", "cuda")
pytestmark = [
    pytest.mark.cuda,
    pytest.mark.skipif(DEVICE.startswith("cuda") and not torch.cuda.is_available(), reason="no CUDA device"),
]
N = len(TERRAIN_TYPES)
HFIELD_TYPES = ("slope_up", "slope_down", "rough")


def _curriculum_env(backend: str, device: str, camera: bool = False) -> LocomotionEnv:
    cfg = EnvCfg(num_envs=N, nthread=1, seed=3)
    cfg.sim.backend = backend
    cfg.terrain.kind, cfg.terrain.num_levels, cfg.terrain.num_cols = "curriculum", 4, N
    cfg.terrain.proportions = dict.fromkeys(TERRAIN_TYPES, 1.0)
    cfg.randomization.push_interval_s = 0.0
    if camera:
        cfg.depth_camera.enabled, cfg.depth_camera.noise_std_m = True, 0.0
        cfg.depth_camera.width, cfg.depth_camera.height = 24, 16
    env = LocomotionEnv(cfg, device=device)
    env.set_terrain_levels(torch.full((N,), 3, device=env.device), torch.arange(N, device=env.device))
    return env


def test_every_terrain_type_on_the_device_matches_mujoco_c():
    ref, dut = _curriculum_env("mujoco_cpu", "cpu"), _curriculum_env("mujoco_warp", DEVICE)
    params = {
        "payload_kg": np.linspace(-0.5, 1.5, N),
        "com_shift_m": np.zeros((N, 3)),
        "friction": np.linspace(0.5, 1.1, N),
        "kp_factor": np.ones(N),
        "kd_factor": np.ones(N),
    }
    ids, start = torch.arange(N), ref.sim.state()
    for env in (ref, dut):
        env.sim.set_physical_params(list(range(N)), **params)
        env.delay_substeps[:] = torch.arange(N, device=env.device) % 3
        env.sim.set_root_and_joints(ids.to(env.device), start.qpos.to(env.device), start.qvel.to(env.device))
    g = torch.Generator().manual_seed(0)
    for _ in range(50):
        actions = 0.3 * torch.randn(N, 6, generator=g)
        ref.step(actions)
        dut.step(actions.to(dut.device))
    diff = (ref.base_pos_w - dut.base_pos_w.cpu()).abs().amax(dim=1)
    types = [ref.terrain.type_names[int(t)] for t in ref.terrain.terrain_type()]
    ref.close()
    dut.close()
    # Measured on Warp's CPU device: every type within 2e-7 m but rough ground, 3.3 cm: the engines collide
    # with heightfields by different algorithms, so random actions on bumps drift apart.
    for name, d in zip(types, diff.tolist(), strict=True):
        assert d <= (0.05 if name in HFIELD_TYPES else 1e-3), (name, d)


def test_the_captured_graph_on_the_device_steps_as_plain_launches():
    scene = build_scene(FlatTerrain())
    graph, plain = (MujocoWarpSim(scene, 3, 4, device=DEVICE, graph_capture=g) for g in (True, False))
    q0 = torch.zeros(3, 13, device=DEVICE)
    q0[:, 2], q0[:, 3] = 0.66, 1.0
    q0[:, 7:] = torch.tensor(P1.default_joint_pos_rad, device=DEVICE)
    for sim in (graph, plain):
        sim.set_root_and_joints(torch.arange(3, device=DEVICE), q0, torch.zeros(3, 12, device=DEVICE))
    for k in range(25):
        phase = torch.tensor(k * 0.02 * 2 * np.pi * 1.5) + torch.arange(6) * 0.7
        targets = (torch.tensor(P1.default_joint_pos_rad) + 0.3 * torch.sin(phase)).to(DEVICE)
        graph.step(targets.expand(3, 6))
        plain.step(targets.expand(3, 6))
    assert graph.graph_capture and graph._graph is not None, "the step was not captured on the device"
    torch.testing.assert_close(graph.qpos, plain.qpos, atol=1e-5, rtol=0)
    graph.close()
    plain.close()


def test_depth_on_the_device_matches_mj_ray_on_the_host():
    env = _curriculum_env("mujoco_warp", DEVICE, camera=True)
    for _ in range(3):
        env.step(torch.zeros(N, 6, device=env.device))
    cam, cfg = env.camera, env.camera.cfg
    depth = cam.capture(env.terrain.mesh_index(), env.base_pos_w, env.base_quat).cpu()
    assert str(cam.raycaster.device).startswith(DEVICE.split(":")[0])  # rendered on the device under test
    pos, rot = (t.cpu().double().numpy() for t in cam.pose(env.base_pos_w, env.base_quat))
    pixels = range(0, cfg.width * cfg.height, 5)
    for e in range(N):
        m, data, f = env.sim.model_of(e), env.sim.data_of(e), float(cam.focal_px[e])
        size = (cfg.width, cfg.height)
        ref, _ = mj_ray_depth(m, data, pos[e], rot[e], f, size, cfg.far_m, cam.max_range_m, pixels=pixels)
        got = depth[e].flatten()[list(pixels)].double().numpy()
        np.testing.assert_allclose(got, ref, atol=1e-3, err_msg=env.terrain.type_names[e])
    env.close()
