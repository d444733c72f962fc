"""Where one PPO iteration of ``vmts train`` spends its time, beside raw MuJoCo stepping, in one run.

Run:  python benchmarks/training_loop.py [--preset cpu] [--method blind] [--iters 8] [--repeats 3]
      python benchmarks/training_loop.py --preset cpu_terrain --method vmts_teacher --out results/...json

Each repeat builds a fresh trainer of the preset (the quick start by default: Blind, flat ground,
1024 robots, [128, 128] networks, the paper's reward table) and:

1. trains ``--iters`` iterations after one warm-up iteration, untouched, and reports collection
   (env steps + acting), update and samples/s end to end (what ``vmts train`` prints);
2. steps the same robots' own models, states and last controls with one multi-threaded
   ``mujoco.rollout`` call per policy step (no env logic, same threads and decimation): raw MuJoCo,
   the ceiling of the CPU backend, in policy steps/s; collection is quoted as a share of it;
3. trains ``--profile-iters`` more iterations with timers around the parts of the loop: the env
   step's physics (the MuJoCo rollout, and the backend's bookkeeping around it), base state and height
   scan, reward inputs, terminations, rewards, resets and episode logs, observations and the NaN
   guard's checks; acting and storage; the update's mini-batch gathering, actor and critic forward
   passes, backward, gradient clipping, optimizer step and normalizer update. The timers add a little
   overhead, which is why step 1 is measured without them.

Figures on a shared 2-core machine move by ~10-20% from minute to minute; the repeats give the range,
and the ratio to raw MuJoCo is measured minutes apart from the training it is compared with.
"""

from __future__ import annotations

import argparse
import functools
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import torch
from mujoco import rollout

from vmts.envs import locomotion
from vmts.measurements import default_out, write_results
from vmts.training.config import preset
from vmts.training.runner import Trainer


class Timers:
    """Accumulated wall seconds per label of functions wrapped with :meth:`wrap`."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self._patches: list[tuple[object, str, object]] = []

    def wrap(self, owner: object, name: str, label: str) -> None:
        """Replace ``owner.name`` by a timed call of itself (undone by :meth:`restore`); absent: nothing."""
        fn = getattr(owner, name, None)
        if fn is None:  # another version of the code (the benchmark also profiles older commits)
            return

        @functools.wraps(fn)
        def timed(*args: object, **kwargs: object) -> object:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[label] += time.perf_counter() - t0

        self._patches.append((owner, name, owner.__dict__.get(name) if hasattr(owner, "__dict__") else None))
        setattr(owner, name, timed)

    def wrap_generator(self, owner: object, name: str, label: str) -> None:
        """Time each ``next()`` of the generators ``owner.name`` returns."""
        fn = getattr(owner, name)

        def timed_gen(*args: object, **kwargs: object) -> object:
            gen = fn(*args, **kwargs)
            while True:
                t0 = time.perf_counter()
                try:
                    item = next(gen)
                except StopIteration:
                    self.seconds[label] += time.perf_counter() - t0
                    return
                self.seconds[label] += time.perf_counter() - t0
                yield item

        self._patches.append((owner, name, owner.__dict__.get(name) if hasattr(owner, "__dict__") else None))
        setattr(owner, name, timed_gen)

    def restore(self) -> None:
        """Undo every wrap, last first."""
        for owner, name, original in reversed(self._patches):
            if original is None:
                delattr(owner, name)
            else:
                setattr(owner, name, original)
        self._patches.clear()


def raw_mujoco_steps_per_s(trainer: Trainer, steps: int) -> float:
    """Policy steps/s of one multi-threaded ``mujoco.rollout`` call per step over the env's own models and states."""
    sim = trainer.env.sim
    n, spec = trainer.env.num_envs, mujoco.mjtState.mjSTATE_FULLPHYSICS
    models = [sim.model_of(i) for i in range(n)]
    datas = [sim.data_of(i) for i in range(n)]
    state = np.stack([_full_state(m, d, spec) for m, d in zip(models, datas, strict=True)])
    ctrl = np.repeat(np.stack([d.ctrl.copy() for d in datas])[:, None], sim.decimation, axis=1)
    threads = sim.nthread
    out_s = np.zeros((n, sim.decimation, state.shape[1]))
    out_d = np.zeros((n, sim.decimation, models[0].nsensordata))
    # one MjData per thread and layout: a rollout call takes models of one layout (curriculum: one per type);
    # older commits (profiled too) kept the runs in the private _runs
    runs = [(a, b) for a, b, _ in getattr(sim, "layout_runs", None) or sim._runs]
    with rollout.Rollout(nthread=threads) as pool:
        thread_datas = {a: [mujoco.MjData(models[a]) for _ in range(threads)] for a, _ in runs}

        def step() -> None:
            for a, b in runs:
                pool.rollout(
                    models[a:b],
                    thread_datas[a],
                    state[a:b],
                    ctrl[a:b],
                    skip_checks=True,
                    nstep=sim.decimation,
                    state=out_s[a:b],
                    sensordata=out_d[a:b],
                )
            state[:] = out_s[:, -1]

        step()
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        return steps * n / (time.perf_counter() - t0)


def _full_state(model: mujoco.MjModel, data: mujoco.MjData, spec: mujoco.mjtState) -> np.ndarray:
    out = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, out, spec)
    return out


def instrument(trainer: Trainer, timers: Timers) -> None:
    """Put timers around the parts of the env step, acting and the update."""
    env, alg = trainer.env, trainer.alg
    sim = env.sim
    for name in ("_step_chunks", "_step_share"):  # this code's name, and that of older commits
        timers.wrap(sim, name, "_share")  # per thread; summed over threads, reported per thread below
    timers.wrap(sim, "step", "env: physics (backend step)")
    for name, label in (
        ("_refresh_base_state", "env: base state + height scan"),
        ("_reward_inputs", "env: reward inputs"),
        ("_termination_causes", "env: terminations"),
        ("_rewards", "env: rewards"),
        ("_log_episodes", "env: resets + episode logs"),
        ("_reset_envs", "env: resets + episode logs"),
        ("_observe", "env: observations"),
    ):
        timers.wrap(env, name, label)
    timers.wrap(locomotion, "_finite_rows", "env: NaN guard (observation check)")
    # today's names: the env's parts are functions and objects of their own modules
    timers.wrap(env, "_advance_trackers", "env: reward inputs")
    for name, label in (
        ("gather_reward_inputs", "env: reward inputs"),
        ("termination_causes", "env: terminations"),
        ("finite_rows", "env: NaN guard (observation check)"),
    ):
        timers.wrap(locomotion, name, label)  # looked up as the module's globals at each call
    reward_sum = getattr(locomotion, "RewardSum", None)
    if reward_sum is not None:
        timers.wrap(reward_sum, "__call__", "env: rewards")
    timers.wrap(env, "step", "env.step (total)")
    timers.wrap(alg, "act", "act (policy forward + sampling)")
    timers.wrap(alg, "process_env_step", "storage (process_env_step)")
    timers.wrap(alg, "compute_returns", "returns (GAE)")
    timers.wrap(alg, "update", "update (total)")
    timers.wrap_generator(alg.storage, "mini_batch_generator", "update: mini-batch gathering")
    timers.wrap(alg.actor, "forward", "update+act: actor forward")
    timers.wrap(alg.critic, "forward", "update+act: critic forward")
    timers.wrap(torch.autograd, "backward", "update: backward")
    timers.wrap(torch.nn.utils, "clip_grad_norm_", "update: gradient clipping")
    timers.wrap(alg.optimizer, "step", "update: optimizer step")
    timers.wrap(alg.actor, "update_normalization", "update: normalizer update")
    timers.wrap(alg.critic, "update_normalization", "update: normalizer update")


def measure(preset_name: str, method: str, iters: int, profile_iters: int, raw_steps: int) -> dict:
    cfg = preset(preset_name)
    cfg.method = method
    cfg.save_interval, cfg.max_minutes = 10_000, 0.0
    with tempfile.TemporaryDirectory() as run:
        cfg.max_iterations = iters + 1
        trainer = Trainer(cfg, run_dir=run)
        trainer.learn()
        rows = (Path(run) / "metrics.csv").read_text().splitlines()
        header = rows[0].split(",")
        data = [dict(zip(header, r.split(","), strict=False)) for r in rows[2:]]  # the warm-up left out
        collect = float(np.mean([float(r["collect_s"]) for r in data]))
        update = float(np.mean([float(r["learn_s"]) for r in data]))
        raw = raw_mujoco_steps_per_s(trainer, raw_steps)

        timers = Timers()
        instrument(trainer, timers)
        trainer.cfg.max_iterations = trainer.iteration + profile_iters
        trainer.learn()
        timers.restore()
        trainer.close()
    n = cfg.env.num_envs * cfg.num_steps_per_env
    per_it = {k: v / profile_iters for k, v in timers.seconds.items()}
    share = per_it.pop("_share", 0.0) / trainer.env.sim.nthread
    parts = {"env: physics, MuJoCo rollout (mean per thread)": share, **per_it}
    collect_env_s = n / raw
    return {
        "collect_s": round(collect, 3),
        "update_s": round(update, 3),
        "samples_per_s": round(n / (collect + update)),
        "raw_mujoco_policy_steps_per_s": round(raw),
        "raw_mujoco_s_per_iteration": round(collect_env_s, 3),
        "collection_over_raw": round(collect_env_s / collect, 3),
        "profile_s_per_iteration": {k: round(v, 4) for k, v in sorted(parts.items())},
    }


def report(r: dict) -> str:
    lines = [
        f"samples/s {r['samples_per_s']} | collect {r['collect_s']} s + update {r['update_s']} s | raw MuJoCo "
        f"{r['raw_mujoco_policy_steps_per_s']} policy steps/s ({r['raw_mujoco_s_per_iteration']} s of stepping per "
        f"iteration): collection at {r['collection_over_raw']:.2f} of raw"
    ]
    for k, v in r["profile_s_per_iteration"].items():
        lines.append(f"    {k:45s} {1000 * v:8.1f} ms/iteration")
    return "\n".join(lines)


def main(argv: list[str] | None = None, run: Callable[..., dict] = measure) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--method", default="blind")
    ap.add_argument("--iters", type=int, default=8, help="timed iterations after one warm-up iteration")
    ap.add_argument("--profile-iters", type=int, default=3, help="iterations with timers around the parts")
    ap.add_argument("--raw-steps", type=int, default=60, help="policy steps of the raw MuJoCo measurement")
    ap.add_argument("--repeats", type=int, default=3, help="fresh trainers, one after another")
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args(argv)
    for name in ("iters", "profile_iters", "raw_steps", "repeats"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    results = []
    for k in range(args.repeats):
        r = run(args.preset, args.method, args.iters, args.profile_iters, args.raw_steps)
        print(f"repeat {k + 1}/{args.repeats}: {report(r)}", flush=True)
        results.append(r)
    sps = [r["samples_per_s"] for r in results]
    ratio = [r["collection_over_raw"] for r in results]
    summary = {
        "samples_per_s_range": [min(sps), max(sps)],
        "collection_over_raw_range": [min(ratio), max(ratio)],
    }
    print(f"samples/s {min(sps)}-{max(sps)}, collection at {min(ratio):.2f}-{max(ratio):.2f} of raw MuJoCo")
    if args.out:
        settings = {k: v for k, v in vars(args).items() if k != "out"}
        write_results(args.out, settings, summary=summary, repeats=results)


if __name__ == "__main__":
    main()
