"""Microseconds per robot-physics-step of the P1 under solver settings, on walking robots, in one run.

Run:  python benchmarks/step_cost.py [--checkpoint CKPT] [--envs 1024] [--steps 20] [--repeats 3]
          [--out results/training_loop/step_cost.json]

The checkpoint's deterministic actor walks ``--envs`` robots of its own training env (on flat
ground and on the curriculum) for 50 policy steps; then the next ``--steps`` policy steps are
recorded (each robot's full physics state and its servo targets). Each variant copies the env's
own models, changes one group of ``mjOption`` settings and re-steps the recorded states with
their recorded controls through ``mujoco.rollout`` (4 substeps per policy step, one thread, so the
figure is the cost on one core). Reported per variant and world: microseconds per robot-physics-step
(range over ``--repeats``, the variants interleaved within each repeat) and its ratio to ``base``.
The same states are stepped by every variant, so the cost compares like for like; whether a variant
keeps the gait is a separate question (walk the policy under it: ``vmts eval``).
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import mujoco
import numpy as np
import torch
from mujoco import rollout

from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.policy import load_policy, load_train_cfg
from vmts.measurements import write_results

VARIANTS: dict[str, dict[str, object]] = {
    "base": {},
    "iterations_5": {"iterations": 5, "ls_iterations": 10},
    "iterations_3": {"iterations": 3, "ls_iterations": 6},
    "euler": {"integrator": mujoco.mjtIntegrator.mjINT_EULER},
    "cg_solver": {"solver": mujoco.mjtSolver.mjSOL_CG},
    "elliptic_cone": {"cone": mujoco.mjtCone.mjCONE_ELLIPTIC},
    "no_warmstart": {"disableflags": mujoco.mjtDisableBit.mjDSBL_WARMSTART},
}
"""Variant -> the mjOption fields it sets (``disableflags`` is OR-ed into the model's)."""

SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


def record(
    checkpoint: str, terrain: str, envs: int, steps: int
) -> tuple[list[mujoco.MjModel], np.ndarray, np.ndarray, int]:
    """The env's models, [steps, N, nstate] recorded states and [steps, N, decimation, nu] controls."""
    train_cfg, data = load_train_cfg(checkpoint)
    cfg = train_cfg.env
    cfg.num_envs, cfg.seed, cfg.terrain.kind = envs, 7, terrain
    env = LocomotionEnv(cfg, device="cpu")
    policy = load_policy(data, train_cfg, env)
    if terrain == "curriculum":
        env.set_terrain_levels(
            torch.randint(0, cfg.terrain.num_levels, (envs,), generator=torch.Generator().manual_seed(0))
        )
    obs = env.get_observations()
    sim = env.sim
    states, ctrls = [], []
    for t in range(50 + steps):
        if t >= 50:
            datas = [sim.data_of(i) for i in range(envs)]
            s = np.zeros((envs, mujoco.mj_stateSize(sim.model_of(0), SPEC)))
            for i, d in enumerate(datas):
                mujoco.mj_getState(sim.model_of(i), d, s[i], SPEC)
            states.append(s)
        obs, _, dones, _ = env.step(policy(obs))
        policy.reset(dones)
        if t >= 50:
            ctrls.append(np.stack([np.repeat(sim.data_of(i).ctrl[None], sim.decimation, 0) for i in range(envs)]))
    models = [sim.model_of(i) for i in range(envs)]
    runs = [(a, b) for a, b, _ in sim.layout_runs]
    return models, np.stack(states), np.stack(ctrls), runs


def variant_models(models: list[mujoco.MjModel], settings: dict[str, object]) -> list[mujoco.MjModel]:
    out = []
    for m in models:
        m = copy.copy(m)
        for key, value in settings.items():
            if key == "disableflags":
                m.opt.disableflags |= int(value)
            else:
                setattr(m.opt, key, value)
        out.append(m)
    return out


def time_variant(models: list[mujoco.MjModel], runs, states: np.ndarray, ctrls: np.ndarray) -> float:
    """Microseconds per robot-physics-step of re-stepping every recorded policy step, one thread."""
    n, dec = states.shape[1], ctrls.shape[2]
    with rollout.Rollout(nthread=0) as pool:
        datas = {a: [mujoco.MjData(models[a])] for a, _ in runs}
        t0 = time.perf_counter()
        for s, c in zip(states, ctrls, strict=True):
            for a, b in runs:
                pool.rollout(models[a:b], datas[a], s[a:b], c[a:b], nstep=dec, skip_checks=True)
        wall = time.perf_counter() - t0
    return wall / (len(states) * n * dec) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default="results/teachers/routing/vmts_teacher/model_778.pt")
    ap.add_argument("--envs", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    results: dict[str, dict] = {}
    for terrain in ("flat", "curriculum"):
        models, states, ctrls, runs = record(args.checkpoint, terrain, args.envs, args.steps)
        per = {name: variant_models(models, s) for name, s in VARIANTS.items()}
        times: dict[str, list[float]] = {name: [] for name in VARIANTS}
        for _ in range(args.repeats):
            for name, ms in per.items():
                times[name].append(time_variant(ms, runs, states, ctrls))
        results[terrain] = times
        base = float(np.median(times["base"]))
        print(f"{terrain}: {args.envs} walking robots x {args.steps} policy steps x 4 substeps, one thread")
        for name, ts in times.items():
            print(f"  {name:<14} {min(ts):6.2f}-{max(ts):6.2f} us/robot-step   x{np.median(ts) / base:5.2f} of base")
    settings = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}
    if args.out:
        write_results(args.out, settings, us_per_robot_step=results)


if __name__ == "__main__":
    main()
