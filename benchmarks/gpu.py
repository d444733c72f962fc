"""Throughput of the MuJoCo Warp backend: raw physics, the full env, depth rays, and training with the PPO update.

Run:  python benchmarks/gpu.py [--device cuda] [--sizes 1024 4096 8192] [--seconds 10] [--budget-s 0]
                               [--out results/gpu_bench.json]

For each number of robots, on flat ground and on the curriculum (levels 0-5 as training starts):
policy steps/s of ``MujocoWarpSim.step`` alone (zero PD targets, 4 physics steps each, so physics
steps/s = 4 x; replayed as a captured graph, and on the curriculum also without one) and of the
whole ``LocomotionEnv.step`` (rewards, observations, height scan; random
actions), and training samples/s of the VMTS teacher on the curriculum (collection + PPO update, the
gpu preset's networks) over 3 iterations after a warm-up one; the depth camera's rays/s (the
student's image at every robot, legs included, on the curriculum); and the device memory in use
(all of it, Warp's and torch's: total minus free) and torch's peak. The JSON is rewritten after each
size, and with ``--budget-s`` no new size starts once that many seconds have passed.
Without CUDA it runs on Warp's CPU device with a few robots (default sizes 8 and 32): that proves
the script and backend run, and its figures are not GPU figures. Sized to finish within 8 minutes
on one GPU.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from training_rate import timed_training

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.measurements import default_out, machine_info
from vmts.training.config import preset


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _timed(step, seconds: float, device: str) -> tuple[int, float]:
    step()  # warm-up (kernel compilation on the first call)
    _sync(device)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        step()
        n += 1
    _sync(device)
    return n, time.perf_counter() - t0


def env_cfg(n: int, terrain: str, graph_capture: bool = True) -> EnvCfg:
    cfg = preset("gpu").env
    cfg.num_envs, cfg.seed, cfg.terrain.kind = n, 0, terrain
    cfg.sim.graph_capture = graph_capture
    return cfg


def bench_raw(n: int, device: str, seconds: float, terrain: str, graph_capture: bool = True) -> tuple[float, bool]:
    """Policy steps/s of the backend's step alone, and whether it ran as a captured graph."""
    env = LocomotionEnv(env_cfg(n, terrain, graph_capture), device=device)
    targets = torch.zeros(n, 6, device=device)
    steps, dt = _timed(lambda: env.sim.step(targets), seconds, device)
    graph = bool(getattr(env.sim, "graph_capture", False))
    env.close()
    return steps * n / dt, graph


def bench_env(n: int, device: str, seconds: float, terrain: str) -> float:
    env = LocomotionEnv(env_cfg(n, terrain), device=device)
    g = torch.Generator(device=device).manual_seed(0)
    steps, dt = _timed(lambda: env.step(torch.rand(n, 6, generator=g, device=device) * 2 - 1), seconds, device)
    env.close()
    return steps * n / dt


def bench_depth(n: int, device: str, seconds: float) -> float:
    """Rays/s of the depth camera: every robot's image (legs included) on the curriculum."""
    cfg = env_cfg(n, "curriculum")
    cfg.depth_camera.enabled, cfg.depth_camera.include_legs = True, True
    env = LocomotionEnv(cfg, device=device)
    cam, state = env.camera, env.sim.state()
    args = (env.terrain.mesh_index(), env.base_pos_w, env.base_quat, None, (state.leg_pos_w, state.leg_axis_w))
    frames, dt = _timed(lambda: cam.capture(*args), seconds, device)
    env.close()
    return frames * n * cam.cfg.width * cam.cfg.height / dt


def memory(device: str) -> dict:
    """Device memory in use now (GiB; everything on the GPU) and torch's peak since the last reset."""
    if not device.startswith("cuda"):
        return {}
    free, total = torch.cuda.mem_get_info()
    return {"device_used_gib": (total - free) / 2**30, "torch_peak_gib": torch.cuda.max_memory_allocated() / 2**30}


def bench_train(n: int, device: str, iters: int = 3) -> dict:
    cfg = preset("gpu")
    cfg.method, cfg.device = "vmts_teacher", device
    cfg.env = env_cfg(n, "curriculum")
    return timed_training(cfg, iters)[0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--sizes", nargs="+", type=int, default=None)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--budget-s", type=float, default=0.0, help="start no new size after this many s (0: no limit)")
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    t_start = time.perf_counter()
    gpu = args.device.startswith("cuda")
    sizes = args.sizes or ([1024, 4096, 8192] if gpu else [8, 32])
    out = args.out  # written after each size, so that a run cut by its time limit keeps what it measured
    rows: list[dict] = []
    result = {
        "settings": {"device": args.device, "sizes": sizes, "seconds": args.seconds, "decimation": 4},
        "machine": machine_info(),
        "gpu": torch.cuda.get_device_name() if gpu else None,
        "note": None if gpu else "Warp's CPU device with a few robots: proves the benchmark runs, not GPU figures",
        "rows": rows,
    }
    print(json.dumps(result["settings"]), json.dumps(result["machine"]))
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    for n in sizes:
        if args.budget_s and time.perf_counter() - t_start > args.budget_s:
            print(f"{n} robots skipped: the {args.budget_s:g} s budget is spent", flush=True)
            result["skipped_sizes"] = [*result.get("skipped_sizes", []), n]
            continue
        if gpu:
            torch.cuda.reset_peak_memory_stats()
        row: dict = {"robots": n}
        for terrain in ("flat", "curriculum"):
            raw, graph = bench_raw(n, args.device, args.seconds, terrain)
            row[terrain] = {
                "raw_policy_steps_per_s": raw,
                "raw_physics_steps_per_s": 4 * raw,
                "graph_capture": graph,
                "env_policy_steps_per_s": bench_env(n, args.device, args.seconds, terrain),
            }
        # what the graph gains: the same raw step with plain kernel launches
        row["curriculum"]["raw_policy_steps_per_s_without_graph"] = bench_raw(
            n, args.device, args.seconds, "curriculum", graph_capture=False
        )[0]
        row["depth_rays_per_s"] = bench_depth(n, args.device, args.seconds)
        row["train_curriculum"] = bench_train(n, args.device)
        row["memory"] = memory(args.device)
        rows.append(row)
        Path(out).write_text(json.dumps(result, indent=2) + "\n")
        f, c = row["flat"], row["curriculum"]
        print(
            f"{n:6d} robots | flat: raw {f['raw_policy_steps_per_s']:9.0f}, env {f['env_policy_steps_per_s']:9.0f} "
            f"| curriculum: raw {c['raw_policy_steps_per_s']:9.0f}, env {c['env_policy_steps_per_s']:9.0f} policy "
            f"steps/s | depth {row['depth_rays_per_s']:9.3g} rays/s | train "
            f"{row['train_curriculum']['samples_per_s']:9.0f} samples/s | {row['memory']}",
            flush=True,
        )
    Path(out).write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
