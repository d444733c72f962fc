"""The machine a benchmark ran on, as every benchmark's JSON records it, and the JSON itself."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

import torch

from vmts.outputs import atomic_write_text


def machine_info() -> dict:
    """CPU, core count, Python, torch and its thread count."""
    return {
        "cpu": platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
    }


def write_results(path: str | Path, settings: dict, **results: object) -> None:
    """Write ``{"settings", "machine", **results}`` as JSON to ``path``; print the settings, machine and path."""
    out = {"settings": settings, "machine": machine_info(), **results}
    atomic_write_text(path, json.dumps(out, indent=2) + "\n")
    print(json.dumps(settings), json.dumps(out["machine"]))
    print(f"wrote {path}")
