"""Small JSON summaries for the GPU kit: versions, a pytest JUnit file, and a training run's speed.

python benchmarks/gpu/report.py versions OUT.json
python benchmarks/gpu/report.py junit RESULTS.xml OUT.json
python benchmarks/gpu/report.py train RUN_ROOT OUT.json
"""

from __future__ import annotations

import json
import math
import platform
import statistics
import sys
import xml.etree.ElementTree as ET
from importlib import metadata
from pathlib import Path


def versions() -> dict:
    """Python, the packages the project runs on and the GPU torch sees."""
    out: dict = {"python": platform.python_version(), "machine": platform.machine()}
    for name in ("torch", "numpy", "mujoco", "mujoco-warp", "warp-lang", "rsl-rl-lib", "tensordict", "tyro"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    import torch

    out["cuda_available"] = torch.cuda.is_available()
    if torch.cuda.is_available():
        p = torch.cuda.get_device_properties(0)
        out["gpu"] = {"name": p.name, "memory_gib": p.total_memory / 2**30, "sm_count": p.multi_processor_count}
        out["torch_cuda"] = torch.version.cuda
    import warp as wp

    wp.init()
    out["warp_devices"] = [str(d) for d in wp.get_devices()]
    return out


def junit(xml_path: Path) -> dict:
    """Counts and each test's outcome and time from pytest's ``--junitxml`` file."""
    root = ET.parse(xml_path).getroot()
    suite = root if root.tag == "testsuite" else root.find("testsuite")
    if suite is None:
        raise SystemExit(f"{xml_path} holds no testsuite")
    tests = []
    for case in suite.iter("testcase"):
        outcome = "passed"
        for tag in ("failure", "error", "skipped"):
            el = case.find(tag)
            if el is not None:
                outcome = {"failure": "failed", "error": "error", "skipped": "skipped"}[tag]
                message = (el.get("message") or "")[:500]
                break
        else:
            message = ""
        tests.append(
            {
                "test": f"{case.get('classname')}::{case.get('name')}",
                "outcome": outcome,
                "time_s": float(case.get("time") or 0.0),
                "message": message,
            }
        )
    counts = {k: sum(t["outcome"] == k for t in tests) for k in ("passed", "failed", "error", "skipped")}
    return {"counts": counts, "tests": tests}


def train(run_root: Path) -> dict:
    """Iterations, wall time and samples/s (median and range after the first iteration) of the newest run."""
    from vmts.evaluation.curves import read_metrics  # the project's reader (src/ is on PYTHONPATH)

    runs = sorted((p.parent for p in run_root.glob("**/config.json")), key=lambda p: p.stat().st_mtime)
    if not runs:
        raise SystemExit(f"no run folder under {run_root}")
    m = read_metrics(runs[-1])
    rate = m["samples_per_s"][1:] or m["samples_per_s"]
    config = json.loads((runs[-1] / "config.json").read_text())
    length = m["mean_episode_length_s"][-1] if "mean_episode_length_s" in m else math.nan
    return {
        "run": str(runs[-1]),
        "method": config["method"],
        "num_envs": config["env"]["num_envs"],
        "terrain": config["env"]["terrain"]["kind"],
        "device": config["device"],
        "iterations": int(m["iteration"][-1]),
        "wall_s": m["wall_s"][-1],
        "samples_per_s_median": statistics.median(rate),
        "samples_per_s_min": min(rate),
        "samples_per_s_max": max(rate),
        "collect_s_median": statistics.median(m["collect_s"]),
        "learn_s_median": statistics.median(m["learn_s"]),
        "mean_episode_length_s_last": None if math.isnan(length) else length,  # None: no episode ended yet
    }


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("versions", "junit", "train"):
        raise SystemExit(__doc__)
    if argv[0] == "versions":
        result, out = versions(), argv[1]
    elif argv[0] == "junit":
        result, out = junit(Path(argv[1])), argv[2]
    else:
        result, out = train(Path(argv[1])), argv[2]
    Path(out).write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
