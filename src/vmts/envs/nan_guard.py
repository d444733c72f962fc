"""The NaN guard's two pieces: making a void env's state finite, and finding envs with non-finite observations."""

from __future__ import annotations

import dataclasses
from typing import cast

import torch
from tensordict import TensorDict

from vmts.sim import SimState


def sanitized(state: SimState, invalid: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> SimState:
    """``state`` with the rows of the ``invalid`` envs made finite.

    Their qpos and qvel become [N, nq] ``qpos`` and [N, nv] ``qvel`` of before the step, and
    non-finite sensor values 0 (those envs are reset before anyone reads them).
    """
    rows = invalid[:, None]
    fields = {}
    for f in dataclasses.fields(state):
        v = getattr(state, f.name)
        if f.name == "qpos":
            v = torch.where(rows, qpos, v)
        elif f.name == "qvel":
            v = torch.where(rows, qvel, v)
        elif v is not None and v.is_floating_point():
            v = torch.where(invalid.view(-1, *([1] * (v.dim() - 1))), torch.nan_to_num(v, 0.0, 0.0, 0.0), v)
        fields[f.name] = v
    return SimState(**fields)


def finite_rows(obs: TensorDict) -> torch.Tensor:
    """[N] bool: every observation value of the env is finite.

    First one sum over every value: a NaN or an infinity anywhere makes it non-finite, so a finite
    sum clears every row at once (the usual case); only a non-finite one (or an overflow of huge
    finite values) looks at each row.
    """
    leaves = cast(list[torch.Tensor], list(obs.values(include_nested=True, leaves_only=True)))
    if torch.isfinite(torch.stack([v.sum() for v in leaves]).sum()):
        return torch.ones(obs.batch_size[0], dtype=torch.bool, device=obs.device)
    ok = torch.ones(obs.batch_size[0], dtype=torch.bool, device=obs.device)
    for v in leaves:
        ok &= torch.isfinite(v.reshape(v.shape[0], -1)).all(dim=1)
    return ok
