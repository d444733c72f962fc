"""Where a physics step's time goes on each terrain type: MuJoCo's own timers, robots walking.

Run:  python benchmarks/terrain_timers.py [--envs 64] [--policy CHECKPOINT] [--out results/terrain_timers.json]

For flat ground and each terrain type (worlds of that type only, curriculum levels 0-5), ``--envs``
robots walk for 60 policy steps under the trained terrain policy; then each robot's state is
stepped ``--steps`` more physics steps, one robot at a time, with MuJoCo's timers on (a Python
clock callback, which inflates every figure by the same per-call overhead: compare the columns,
not the absolute values). Printed per world: contacts and constraint rows per step and the mean
microseconds of a step in collision (broad phase, then mid- and narrow phase), constraint
building and solving, and kinematics.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.evaluation.policy import load_policy, load_train_cfg
from vmts.measurements import default_out, write_results
from vmts.terrain import TERRAIN_TYPES

TIMERS = {
    "step": mujoco.mjtTimer.mjTIMER_STEP,
    "collision": mujoco.mjtTimer.mjTIMER_POS_COLLISION,
    "broad_phase": mujoco.mjtTimer.mjTIMER_COL_BROAD,
    "mid_narrow_phase": mujoco.mjtTimer.mjTIMER_COL_NARROW,
    "make_constraint": mujoco.mjtTimer.mjTIMER_POS_MAKE,
    "solve_constraint": mujoco.mjtTimer.mjTIMER_CONSTRAINT,
    "kinematics": mujoco.mjtTimer.mjTIMER_POS_KINEMATICS,
}


def measure(world: str, n: int, steps: int, checkpoint: str) -> dict:
    """Timer means (us per physics step), contacts and constraint rows of one world."""
    cfg = EnvCfg(num_envs=n, seed=0, nthread=1)
    if world != "flat":
        cfg.terrain.kind = "curriculum"
        cfg.terrain.proportions = {world: 1.0}
    env = LocomotionEnv(cfg)
    train_cfg, data = load_train_cfg(checkpoint)
    policy = load_policy(data, train_cfg, env)
    obs = env.get_observations()
    for _ in range(60):
        obs = env.step(policy(obs))[0]
    totals = dict.fromkeys(TIMERS, 0.0)
    ncon = nefc = 0
    for i in range(n):
        model, d = env.sim.model_of(i), env.sim.data_of(i)
        for t in d.timer:
            t.duration, t.number = 0.0, 0
        for _ in range(steps):
            mujoco.mj_step(model, d)
            ncon += d.ncon
            nefc += d.nefc
        for name, timer in TIMERS.items():
            totals[name] += d.timer[timer].duration
    env.close()
    count = n * steps
    row = {name: round(1e3 * total / count, 2) for name, total in totals.items()}  # ms -> us
    return {"contacts": round(ncon / count, 2), "constraint_rows": round(nefc / count, 1), **row}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=20, help="timed physics steps per robot")
    ap.add_argument("--policy", default="results/terrain_blind/model_2096.pt")
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    if not Path(args.policy).is_file():
        ap.error(f"--policy {args.policy!r} is not a file")
    print(f"{args.envs} robots x {args.steps} physics steps per world, policy {args.policy}")
    mujoco.set_mjcb_time(lambda: time.perf_counter() * 1e3)  # ms, MuJoCo's timer unit
    rows = {}
    try:
        for world in ("flat", *TERRAIN_TYPES):
            rows[world] = r = measure(world, args.envs, args.steps, args.policy)
            print(f"  {world:12s} " + " ".join(f"{k} {v}" for k, v in r.items()))
    finally:
        mujoco.set_mjcb_time(None)
    write_results(args.out, vars(args), unit="us per physics step", worlds=rows)


if __name__ == "__main__":
    main()
