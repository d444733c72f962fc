"""The machine a benchmark ran on, as every benchmark's JSON records it."""

from __future__ import annotations

import os
import platform

import torch


def machine_info() -> dict:
    """CPU, core count, Python, torch and its thread count."""
    return {
        "cpu": platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
    }
