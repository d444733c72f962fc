"""How long the deploy loop takes, from a joint state's arrival to the command it leads to, in one run.

Run:  python benchmarks/deploy_latency.py [--seconds 60] [--out results/deploy/latency.json]

Needs ``pip install -e '.[deploy]'``. For the committed VMTS student (depth from the simulated
D435i over shared memory) and the committed Blind policy (no depth), it exports the checkpoint,
starts ``vmts sim-robot`` on flat ground and ``vmts deploy`` with a fixed 0.4 m/s command for
``--seconds`` and reads the deploy log's exit record: per loop tick (2 ms period) the compute time of
a tick without a policy step and of a tick with one (the runner itself: observation, history, depth
input, ONNX, clipping), and the age of the newest joint state when its command was published
(state received -> command published, which includes waiting for the next tick). p50 and p99.
First, the runner alone: ``PolicyRunner.step`` timed in this process over 3000 steps of synthetic
states (and depth frames when due), without the SDK or a simulator beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from vmts.measurements import default_out, write_results

POLICIES = {
    "vmts_student": ("results/students/vmts_student/model_600.pt", "sim"),
    "blind": ("results/teachers/blind/model_1400.pt", "none"),
}
VMTS = [sys.executable, "-m", "vmts.cli"]


def runner_alone(name: str, checkpoint: str, steps: int = 3000) -> dict:
    """p50/p99 (ms) of ``PolicyRunner.step`` alone, in this process: the runner's own cost, no SDK, no simulator."""
    import numpy as np

    from vmts.deploy.runner import PolicyRunner, RobotState

    tmp = Path(tempfile.mkdtemp(prefix=f"runner_{name}_"))
    subprocess.run([*VMTS, "export", "--checkpoint", checkpoint, "--output", str(tmp)], check=True, capture_output=True)
    runner = PolicyRunner(tmp)
    rng = np.random.default_rng(0)
    d = runner.meta.depth
    times = []
    for _ in range(steps):
        state = RobotState(
            rng.normal(0, 0.2, 6),
            rng.normal(0, 1, 6),
            np.array([1.0, 0, 0, 0]),
            rng.normal(0, 0.3, 3),
            np.array([0.4, 0, 0]),
        )
        frame = (
            rng.uniform(0.3, 2.0, (d.height, d.width)).astype(np.float32)
            if d is not None and runner.needs_depth
            else None
        )
        t0 = time.perf_counter()
        runner.step(state, frame)
        times.append(time.perf_counter() - t0)
    ms = np.array(times[100:]) * 1000
    return {
        "runner_step_ms_p50": round(float(np.percentile(ms, 50)), 3),
        "runner_step_ms_p99": round(float(np.percentile(ms, 99)), 3),
    }


def measure(name: str, checkpoint: str, depth: str, seconds: float, domain: int) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix=f"latency_{name}_"))
    subprocess.run([*VMTS, "export", "--checkpoint", checkpoint, "--output", str(tmp)], check=True, capture_output=True)
    env = os.environ | {"ROBOT_TYPE": "PF_P441C", "MROS_DOMAIN_ID": str(domain)}
    camera = ["--policy", str(tmp), "--camera-size", "128", "80"] if depth == "sim" else []
    sim = subprocess.Popen(
        [
            *VMTS,
            "sim-robot",
            "--course",
            "flat",
            *camera,
            "--duration-s",
            str(seconds + 8),
            "--output",
            str(tmp / "sim.json"),
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    time.sleep(3.0)
    subprocess.run(
        [*VMTS, "deploy", "--policy", str(tmp), "--command-source", "fixed", "--command", "0.4", "0", "0"]
        + ["--depth-source", depth, "--duration-s", str(seconds), "--log", str(tmp / "deploy.jsonl")],
        env=env,
        capture_output=True,
        timeout=seconds + 60,
    )
    sim.wait(timeout=60)
    records = [json.loads(line) for line in (tmp / "deploy.jsonl").read_text().splitlines()]
    exit_rec = next(r for r in records if r.get("event") == "exit")
    walked = json.loads((tmp / "sim.json").read_text())
    return {
        k: v for k, v in exit_rec.items() if k.endswith(("_p50", "_p99")) or k in ("ticks", "policy_steps", "reason")
    } | {
        "distance_m": walked["distance_m"],
        "realtime_factor": walked["realtime_factor"],
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    results = {}
    for name, (ckpt, _) in POLICIES.items():
        alone = runner_alone(name, ckpt)
        print(
            f"{name:<13} the runner alone: {alone['runner_step_ms_p50']:.3f}/"
            f"{alone['runner_step_ms_p99']:.3f} ms (p50/p99)"
        )
        results[name] = alone
    for i, (name, (ckpt, depth)) in enumerate(POLICIES.items()):
        r = measure(name, ckpt, depth, args.seconds, 60 + i)
        results[name] |= r
        print(
            f"{name:<13} depth {depth:<4} tick {r['tick_ms_p50']:.3f}/{r['tick_ms_p99']:.3f} ms, "
            f"policy tick {r['policy_tick_ms_p50']:.3f}/{r['policy_tick_ms_p99']:.3f} ms, "
            f"state -> command {r['state_to_command_ms_p50']:.3f}/{r['state_to_command_ms_p99']:.3f} ms (p50/p99); "
            f"{r['policy_steps']} policy steps, walked {r['distance_m']} m, ended by: {r['reason']}"
        )
    if args.out:
        write_results(args.out, vars(args), policies=results)


if __name__ == "__main__":
    main()
