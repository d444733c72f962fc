"""The machine a measurement ran on, and the one JSON layout of every benchmark and analysis result.

The throughput and cost scripts of ``benchmarks/`` write ``{"settings", "machine", ...its figures}``
through :func:`write_results` to ``logs/benchmarks/<script>.json`` unless ``--out`` names a file (the
committed ones live under ``results/``); ``benchmarks/gpu.py`` writes the same layout itself after
each size, so that a run cut by its time limit keeps what it measured. The scripts of ``analysis/``
read runs and eval JSONs into tables and plots; those that measure something themselves record the
machine with :func:`machine_info`.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

import mujoco
import torch

from vmts.outputs import atomic_write_text


def machine_info() -> dict:
    """Host, CPU architecture and name, core count, Python, torch (and its thread count) and MuJoCo versions."""
    return {
        "host": platform.node(),
        "cpu": platform.machine(),
        "cpu_name": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "mujoco": mujoco.__version__,
    }


def default_out(script: str) -> str:
    """``logs/benchmarks/<script>.json``: where a script's results go unless ``--out`` names a file."""
    return f"logs/benchmarks/{Path(script).stem}.json"


def write_results(path: str | Path, settings: dict, **results: object) -> None:
    """Write ``{"settings", "machine", **results}`` as JSON to ``path``; print the settings, machine and path."""
    out = {"settings": settings, "machine": machine_info(), **results}
    atomic_write_text(path, json.dumps(out, indent=2) + "\n")
    print(json.dumps(settings), json.dumps(out["machine"]))
    print(f"wrote {path}")
