"""Checkpoints: plain tensors and builtins, written atomically and loaded with ``weights_only``."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from vmts.errors import ConfigError

if TYPE_CHECKING:
    from vmts.envs.locomotion import LocomotionEnv
    from vmts.training.config import TrainCfg


class CheckpointError(ConfigError):
    """A checkpoint is missing, unreadable or not a vmts checkpoint."""


REQUIRED_KEYS = ("iter", "train_cfg")
MODEL_KEYS = ("actor_state_dict", "student_state_dict")
"""A checkpoint holds an RL actor (and critic) or a distilled student (and its teacher)."""


def save_checkpoint(path: str | Path, payload: dict) -> None:
    """Write ``payload`` to ``path`` via a temporary file, so a crash never leaves half a file."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


SLIM_DROPS = ("optimizer_state_dict", "critic_optimizer_state_dict")
"""What :func:`slim_checkpoint` removes: what only resuming a run needs (Adam's moments are 2/3 of a file;
the second is the optimizer of a student's RL critic)."""


def slim_checkpoint(path: str | Path, output: str | Path | None = None) -> tuple[int, int]:
    """Drop the optimizer state of a checkpoint (in place, or into ``output``); (bytes before, bytes after).

    A slim checkpoint evaluates, exports and plays as before; a run cannot resume from it (it is
    marked ``"slim": True`` and ``--resume`` refuses it by name).

    Raises:
        CheckpointError: the file is not a readable vmts checkpoint.
    """
    path = Path(path)
    data = load_checkpoint(path)
    before = path.stat().st_size
    for key in SLIM_DROPS:
        data.pop(key, None)
    data["slim"] = True
    out = Path(output) if output else path
    save_checkpoint(out, data)
    return before, out.stat().st_size


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict:
    """Load a checkpoint safely (no arbitrary unpickling).

    Raises:
        CheckpointError: the file is missing, corrupt, or lacks the vmts keys.

    """
    path = Path(path)
    if path.is_dir():
        found = sorted(path.glob("model_*.pt"), key=lambda p: (len(p.name), p.name))
        hint = f"; it holds {', '.join(p.name for p in found[-3:])}" if found else "; it holds no model_*.pt"
        raise CheckpointError(f"checkpoint {str(path)!r} is a folder, expected a model_*.pt file{hint}")
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises several types for corrupt files
        raise CheckpointError(
            f"checkpoint {str(path)!r} is corrupt, not a torch file, "
            f"or holds objects other than tensors and plain data: {exc}"
        ) from exc
    if (
        not isinstance(data, dict)
        or any(k not in data for k in REQUIRED_KEYS)
        or not any(k in data for k in MODEL_KEYS)
    ):
        keys = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise CheckpointError(
            f"checkpoint {str(path)!r} is not a vmts checkpoint (expected keys {REQUIRED_KEYS} and one of "
            f"{MODEL_KEYS}, got {keys})"
        )
    return data


def checkpoint_method(data: dict) -> str:
    """The method a checkpoint was trained with (checkpoints older than the registry are ``blind``)."""
    return str(data.get("method", data["train_cfg"].get("method", "blind")))


def observation_layout(env: LocomotionEnv) -> dict[str, list[list]]:
    """{group: [[term, size], ...]} of every observation group of the env, as checkpoints record it."""
    from vmts.envs.observations import group_layout

    layout = {name: [[t, k] for t, k in group_layout(env, group)] for name, group in env.obs_groups.items()}
    camera = getattr(env, "camera", None)
    history = getattr(env, "proprio_history", None)
    if camera is not None and history is not None:  # the student's groups: image rows and columns, history frames
        layout["depth"] = [["rows", camera.cfg.height], ["cols", camera.cfg.width]]
        if camera.cfg.frames != 1:
            layout["depth"].append(["frames", camera.cfg.frames])
        frames = history.shape[1:]
        layout["proprio_history"] = [["frames", int(frames[0])], ["frame", int(frames[1])]]
    return layout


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


RESUME_OVERRIDES = frozenset(
    {"max_iterations", "max_minutes", "save_interval", "log_root", "experiment", "resume", "device", "torch_threads"}
    | {"env.nthread"}
)
"""Settings a resumed run may change: bookkeeping only (a resumed run trains what its checkpoint trained)."""


def load_train_cfg(checkpoint: str | Path) -> tuple[TrainCfg, dict]:
    """The training config stored in a checkpoint (its method included), and the checkpoint itself.

    Checkpoints written before the method registry hold no method: they are ``blind``; those written
    before heading commands trained with uniform yaw-rate commands and keep them; those written before
    the paper's 4 gate categories and the gate's category prior keep the 7 tile types and no prior, and
    those written before the tracking test of promotion keep legged_gym's half-tile promotion distance,
    and the flat per-type terrain fields of older ones move to their tile types' configs.
    """
    data = load_checkpoint(checkpoint)
    data.setdefault("_path", str(checkpoint))
    return train_cfg_of(data), data


def train_cfg_of(data: dict) -> TrainCfg:
    """The training config of a loaded checkpoint (see :func:`load_train_cfg` for old checkpoints)."""
    from vmts.terrain.config import upgrade_terrain_dict
    from vmts.training.cfg_io import from_dict
    from vmts.training.config import TrainCfg
    from vmts.training.methods import get_method

    stored = data["train_cfg"]
    if "terrain" in stored.get("env", {}):  # older checkpoints: the tile types' parameters as flat fields
        stored = {**stored, "env": {**stored["env"], "terrain": upgrade_terrain_dict(stored["env"]["terrain"])}}
    cfg = from_dict(TrainCfg, stored)
    if "heading_command" not in stored.get("env", {}).get("commands", {}):
        cfg.env.commands.heading_command = False
    if "terrain_categories" not in stored.get("env", {}):
        cfg.env.terrain_categories = "types"
    if "category_prior_std" not in stored.get("teacher", {}):
        cfg.teacher.category_prior_std = 0.0
    terrain = stored.get("env", {}).get("terrain", {})
    if terrain and "promote_tracking" not in terrain:  # legged_gym's distance, no tracking share
        cfg.env.terrain.promote_tracking = 0.0
        if cfg.env.terrain.promote_distance_m is None:
            cfg.env.terrain.promote_distance_m = 0.5 * cfg.env.terrain.tile_size_m
    cfg.method = checkpoint_method(data)
    get_method(cfg.method)
    return cfg


def config_differences(a: dict, b: dict, prefix: str = "") -> list[str]:
    """Dotted names of the settings in which two config dicts differ (tuples and lists compare equal)."""
    out = []
    for key in sorted(set(a) | set(b)):
        name = f"{prefix}{key}"
        x, y = a.get(key), b.get(key)
        if isinstance(x, dict) and isinstance(y, dict) and key not in ("proportions", "weights"):
            out += config_differences(x, y, name + ".")
        elif _plain(x) != _plain(y):
            out.append(name)
    return out


def _plain(v: object) -> object:
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


def describe_differences(
    names: list[str], theirs: dict, mine: dict, theirs_label: str, mine_label: str, limit: int = 4
) -> str:
    """``name = value in <theirs_label>, value in <mine_label>; ...`` for dotted setting names of two config dicts.

    Args:
        names: Dotted names, as :func:`config_differences` returns them.
        theirs: The config dict the first value is read from (e.g. the checkpoint's).
        mine: The config dict the second value is read from (e.g. this run's).
        theirs_label: What ``theirs`` is, for the message.
        mine_label: What ``mine`` is, for the message.
        limit: Names shown; more are marked with " ...".
    """
    shown = "; ".join(
        f"{n} = {_setting_value(theirs, n)!r} {theirs_label}, {_setting_value(mine, n)!r} {mine_label}"
        for n in names[:limit]
    )
    return shown + (" ..." if len(names) > limit else "")


def _setting_value(config: dict, dotted: str) -> object:
    value: object = config
    for key in dotted.split("."):
        value = value.get(key) if isinstance(value, dict) else None
    return list(value) if isinstance(value, tuple) else value
