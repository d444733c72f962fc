"""Distillation samples/s of the depth student at 256 envs (depth camera on, student update included).

Run:  python benchmarks/distillation.py [--teacher results/teachers/vmts_teacher/model_1400.pt]
                                        [--method vmts_student] [--envs 256] [--iters 4]

It builds the student run ``vmts train --method M --teacher CKPT`` would build, then runs
``--iters`` iterations of 24 steps after one warm-up iteration, timing separately: the env step
(physics, rewards, height scan, depth ray casting), the student's action, the teacher's label
(DAgger: the teacher labels every visited state) and the student's update (action MSE + Barlow
Twins through the GRU). Prints and writes the split and the end-to-end samples/s; the goal of the
issue is >= 2.5 k samples/s on 2 cores.
"""

from __future__ import annotations

import argparse
import glob
import time
from pathlib import Path

import torch

from vmts.measurements import default_out, write_results
from vmts.training.runner import build_algorithm_for
from vmts.training.students import load_teacher, student_train_cfg


def measure(method: str, teacher: str, envs: int, iters: int) -> dict:
    from vmts.envs.locomotion import LocomotionEnv

    cfg = student_train_cfg(method, teacher)
    cfg.env.num_envs = envs
    env = LocomotionEnv(cfg.env)
    alg = build_algorithm_for(env, cfg)
    load_teacher(alg, env, cfg)
    alg.train_mode()
    obs = env.get_observations()
    t = {"env_s": 0.0, "student_act_s": 0.0, "teacher_label_s": 0.0, "update_s": 0.0}
    for it in range(iters + 1):
        lap = dict.fromkeys(t, 0.0)
        with torch.inference_mode():
            for _ in range(cfg.num_steps_per_env):
                t0 = time.perf_counter()
                alg.transition.actions = alg.student(obs, stochastic_output=True).detach()
                t1 = time.perf_counter()
                alg.transition.privileged_actions = alg.teacher(obs).detach()
                alg.transition.observations = obs
                t2 = time.perf_counter()
                obs, rewards, dones, extras = env.step(alg.transition.actions)
                t3 = time.perf_counter()
                alg.process_env_step(obs, rewards, dones, extras)
                lap["student_act_s"] += t1 - t0
                lap["teacher_label_s"] += t2 - t1
                lap["env_s"] += t3 - t2
        t4 = time.perf_counter()
        losses = alg.update()
        lap["update_s"] = time.perf_counter() - t4
        if it > 0:  # the first iteration warms up caches and kernels
            for k in t:
                t[k] += lap[k] / iters
    env.close()
    total = sum(t.values())
    samples = envs * cfg.num_steps_per_env
    return {
        "method": method,
        **{k: round(v, 3) for k, v in t.items()},
        "samples_per_s": round(samples / total),
        "share": {k.removesuffix("_s"): round(v / total, 3) for k, v in t.items()},
        "last_losses": {k: round(v, 4) for k, v in losses.items()},
        "student_parameters": sum(p.numel() for p in alg.get_policy().parameters()),
        "depth_image": [cfg.env.depth_camera.height, cfg.env.depth_camera.width],
        "history_length": cfg.env.depth_camera.history_length,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    default = sorted(glob.glob("results/teachers/vmts_teacher/model_*.pt"), key=lambda p: int(Path(p).stem[6:]))
    ap.add_argument("--teacher", default=default[-1] if default else "")
    ap.add_argument("--method", default="vmts_student")
    ap.add_argument("--envs", type=int, default=256)
    ap.add_argument("--iters", type=int, default=4)
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    if args.iters < 1 or args.envs < 1:
        raise SystemExit(f"--iters and --envs must be >= 1, got {args.iters}, {args.envs}")
    if not args.teacher:
        raise SystemExit("no teacher checkpoint: pass --teacher CKPT")
    r = measure(args.method, args.teacher, args.envs, args.iters)
    settings = {"num_envs": args.envs, "steps_per_env": 24, "iters": args.iters, "teacher": args.teacher}
    print(
        f"{r['method']}: {r['samples_per_s']} samples/s | per iteration: env {r['env_s']:.2f} s, "
        f"student act {r['student_act_s']:.2f} s, teacher label {r['teacher_label_s']:.2f} s, "
        f"update {r['update_s']:.2f} s"
    )
    write_results(args.out, settings, result=r)


if __name__ == "__main__":
    main()
