"""Checkpoints: plain tensors and builtins, written atomically and loaded with ``weights_only``."""

from __future__ import annotations

import os
from pathlib import Path

import torch


class CheckpointError(ValueError):
    """A checkpoint is missing, unreadable or not a vmts checkpoint."""


REQUIRED_KEYS = ("actor_state_dict", "critic_state_dict", "iter", "train_cfg")


def save_checkpoint(path: str | Path, payload: dict) -> None:
    """Write ``payload`` to ``path`` via a temporary file, so a crash never leaves half a file."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict:
    """Load a checkpoint safely (no arbitrary unpickling).

    Raises:
        CheckpointError: the file is missing, corrupt, or lacks the vmts keys.

    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises several types for corrupt files
        raise CheckpointError(
            f"checkpoint {str(path)!r} is corrupt, not a torch file, "
            f"or holds objects other than tensors and plain data: {exc}"
        ) from exc
    if not isinstance(data, dict) or any(k not in data for k in REQUIRED_KEYS):
        keys = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise CheckpointError(
            f"checkpoint {str(path)!r} is not a vmts checkpoint (expected keys {REQUIRED_KEYS}, got {keys})"
        )
    return data
