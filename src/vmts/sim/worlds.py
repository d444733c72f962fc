"""Worlds an env can be moved into: models of one robot whose terrain differs.

Two models have the same *layout* when every array of theirs has the same shape (same geoms,
heightfield sizes, BVH nodes, ...). ``mujoco.rollout`` steps a batch of models of one layout with
one set of ``MjData``, and moving an env between worlds of one layout only needs the arrays in
which they differ copied into the env's own model.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np


def array_names(model: mujoco.MjModel) -> list[str]:
    """Names of the model's numpy arrays (``geom_pos``, ``hfield_data``, ...)."""
    return [n for n in dir(model) if not n.startswith("_") and isinstance(getattr(model, n), np.ndarray)]


def layout_key(model: mujoco.MjModel, names: Sequence[str]) -> tuple:
    """The shapes of the named arrays: equal keys = one layout."""
    return tuple(getattr(model, n).shape for n in names)


def differing_arrays(models: Sequence[mujoco.MjModel], names: Sequence[str]) -> list[str]:
    """The named arrays whose values differ somewhere among models of one layout."""
    ref = models[0]
    return [n for n in names if any(not np.array_equal(getattr(ref, n), getattr(m, n)) for m in models[1:])]


def copy_arrays(dst: mujoco.MjModel, src: mujoco.MjModel, names: Sequence[str]) -> None:
    """Copy the named arrays of ``src`` into ``dst`` in place (models of one layout)."""
    for n in names:
        getattr(dst, n)[...] = getattr(src, n)


def label_runs(labels: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal runs of equal labels (each env's world layout) as (start, stop, label)."""
    cuts = np.flatnonzero(np.diff(labels)) + 1
    bounds = [0, *cuts.tolist(), len(labels)]
    return [(a, b, int(labels[a])) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
