"""Checkpoints: plain tensors and builtins, written atomically and loaded with ``weights_only``."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from vmts.envs.locomotion import LocomotionEnv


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


def checkpoint_method(data: dict) -> str:
    """The method a checkpoint was trained with (checkpoints older than the registry are ``blind``)."""
    return str(data.get("method", data["train_cfg"].get("method", "blind")))


def observation_layout(env: LocomotionEnv) -> dict[str, list[list]]:
    """{group: [[term, size], ...]} of every observation group of the env, as checkpoints record it."""
    from vmts.envs.observations import group_layout

    return {name: [[t, k] for t, k in group_layout(env, group)] for name, group in env.obs_groups.items()}


def check_compatible(data: dict, path: str | Path, method: str, env: LocomotionEnv, groups: Iterable[str]) -> None:
    """Refuse a checkpoint of another method, or whose groups ``groups`` had another layout than ``env``'s.

    Checkpoints written before layouts were recorded are checked by their network sizes only.

    Raises:
        CheckpointError: naming both methods, or the group and both layouts.
    """
    theirs = checkpoint_method(data)
    if theirs != method:
        raise CheckpointError(f"checkpoint {str(path)!r} is of method {theirs!r}, expected method {method!r}")
    recorded = data.get("obs_layout")
    if recorded is None:
        return
    mine = observation_layout(env)
    for g in groups:
        a = [list(x) for x in recorded.get(g, [])]
        b = mine.get(g, [])
        if a != b:
            raise CheckpointError(
                f"checkpoint {str(path)!r} was trained with observation group {g!r} = {_fmt(a)}, this env has {_fmt(b)}"
            )


def _fmt(layout: list[list]) -> str:
    return "[" + ", ".join(f"{t}:{k}" for t, k in layout) + "]" if layout else "(absent)"
