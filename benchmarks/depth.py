"""Rays/s of the Warp depth camera beside mujoco.mj_multiRay on the same rays, and the student env's speed.

Run:  python benchmarks/depth.py [--envs 64 256 1024] [--student-envs 256] [--out results/depth_bench.json]

For each env count: the envs stand on the default terrain curriculum; the Warp camera renders
every env's image (default 64 x 40) ``--reps`` times; mj_multiRay casts the same rays (same camera
poses, per-env MuJoCo worlds) in a thread pool of all cores (it releases the GIL). Then the full
student env (depth refresh at 10 Hz, proprio history, terrain, all rewards) steps with random
actions at ``--student-envs`` envs.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
import torch

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.measurements import default_out, write_results


def student_cfg(n: int) -> EnvCfg:
    cfg = EnvCfg(num_envs=n, seed=0)
    cfg.terrain.kind = "curriculum"
    cfg.depth_camera.enabled = True
    return cfg


def multiray_rays_per_s(env: LocomotionEnv, reps: int) -> float:
    cam = env.camera
    pos, rot = cam.pose(env.base_pos_w, env.base_quat)
    w, h = cam.cfg.width, cam.cfg.height
    u = torch.arange(w * h) % w - 0.5 * (w - 1)
    v = torch.div(torch.arange(w * h), w, rounding_mode="floor") - 0.5 * (h - 1)
    datas, jobs = [], []
    group = np.array([1, 0, 0, 0, 0, 0], np.uint8)
    for e in range(env.num_envs):
        m, d = env.sim.model_of(e), env.sim.data_of(e)  # the env's world and state, forward computed
        f = float(cam.focal_px[e])
        dc = torch.stack([torch.ones(w * h), -u / f, -v / f], 1)
        dc = dc / dc.norm(dim=1, keepdim=True)
        vec = (rot[e].double() @ dc.double().T).T.contiguous().numpy().reshape(-1)
        jobs.append((m, d, pos[e].double().numpy(), vec, np.zeros(w * h, np.int32), np.zeros(w * h)))
        datas.append(d)

    def cast(job: tuple) -> None:
        m, d, pnt, vec, gid, dist = job
        mujoco.mj_multiRay(m, d, pnt, vec, group, 1, -1, gid, dist, None, w * h, cam.max_range_m)

    with ThreadPoolExecutor(os.cpu_count()) as pool:
        list(pool.map(cast, jobs))
        t0 = time.perf_counter()
        for _ in range(reps):
            list(pool.map(cast, jobs))
        el = time.perf_counter() - t0
    return reps * env.num_envs * w * h / el


def warp_rays_per_s(env: LocomotionEnv, reps: int, legs: bool) -> float:
    cam = env.camera
    cam.cfg.include_legs = legs
    state = env.sim.state()
    args = (env.terrain.mesh_index(), env.base_pos_w, env.base_quat, None, (state.leg_pos_w, state.leg_axis_w))
    cam.capture(*args)
    t0 = time.perf_counter()
    for _ in range(reps):
        cam.capture(*args)
    return reps * env.num_envs * cam.cfg.width * cam.cfg.height / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, nargs="+", default=[64, 256, 1024])
    ap.add_argument("--student-envs", type=int, default=256)
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    rows = []
    for n in args.envs:
        env = LocomotionEnv(student_cfg(n))
        for _ in range(3):
            env.step(torch.zeros(n, 6))
        w = warp_rays_per_s(env, args.reps, legs=False)
        wl = warp_rays_per_s(env, args.reps, legs=True)
        m = multiray_rays_per_s(env, max(1, args.reps // 3))
        c = env.camera.cfg
        rows.append(
            {
                "num_envs": n,
                "image": [c.width, c.height],
                "warp_rays_per_s": round(w),
                "warp_rays_per_s_with_legs": round(wl),
                "mj_multiray_rays_per_s": round(m),
                "warp_over_multiray": round(w / m, 2),
            }
        )
        print(
            f"{n:5d} envs, {c.width} x {c.height}: Warp {w / 1e6:6.2f} M rays/s ({wl / 1e6:5.2f} M with legs) | "
            f"mj_multiRay {m / 1e6:5.2f} M rays/s"
        )
        env.close()
    n = args.student_envs
    student = {"num_envs": n}
    for legs in (False, True):
        cfg = student_cfg(n)
        cfg.depth_camera.include_legs = legs
        env = LocomotionEnv(cfg)
        g = torch.Generator().manual_seed(0)
        actions = torch.randn(n, 6, generator=g) * 0.5
        for _ in range(5):
            env.step(actions)
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < 6.0:
            env.step(actions)
            steps += 1
        sps = steps * n / (time.perf_counter() - t0)
        env.close()
        student["policy_steps_per_s_with_legs" if legs else "policy_steps_per_s"] = round(sps)
        print(
            f"student env ({n} envs, depth every {env.camera.cfg.update_period_steps} steps, legs {legs}): "
            f"{sps:.0f} policy steps/s"
        )
    write_results(args.out, vars(args), rays=rows, student_env=student)


if __name__ == "__main__":
    main()
