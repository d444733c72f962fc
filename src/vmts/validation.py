"""Config checks that run once per config content.

A config is checked where it enters a component (the trainer, the env, the terrain, an evaluation), and
those entries nest: the trainer checks its env config, whose check covers the terrain's, and the env and
the terrain it builds are entries of their own for the user who builds them alone. :func:`check_once`
makes a nested entry free: a check records the config's ``repr`` (a dataclass's repr holds every field,
nested configs included) on the instance it passed, and a later call on a config with the same
content returns at once. A config changed after its check differs in its repr and is checked again;
a ``copy.deepcopy`` keeps the record with its content (``dataclasses.replace`` makes a new instance
without it, which is checked once more). Checks that read the machine besides the config (free
memory for the robots, a writable log folder) are skipped with the rest for an unchanged config: they
ran when it entered.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

C = TypeVar("C")

_RECORD = "_vmts_checked"
"""Attribute of the instance's ``__dict__``: {check name: repr of the config it passed}."""


def check_once(check: Callable[[C], C]) -> Callable[[C], C]:
    """Wrap ``check(cfg) -> cfg`` (which raises on a bad value) to skip configs it already passed.

    The wrapped check returns what ``check`` returns; for a config it passed before with the same
    content, that is the config itself. Instances without a ``__dict__`` (slotted classes) are always
    checked.
    """
    name = f"{check.__module__}.{getattr(check, '__qualname__', repr(check))}"

    @functools.wraps(check)
    def wrapper(cfg: C) -> C:
        record: dict[str, str] | None = getattr(cfg, "__dict__", {}).get(_RECORD)
        key = repr(cfg)
        if record is not None and record.get(name) == key:
            return cfg
        out = check(cfg)
        _mark(out, name)
        return out

    return wrapper


def _mark(cfg: Any, name: str) -> None:
    """Record that ``cfg``, as it is now, passed the check ``name``."""
    state = getattr(cfg, "__dict__", None)
    if state is None:
        return
    record = dict(state.get(_RECORD, {}))  # a copy: a shallow copy of the config shares the dict
    record[name] = repr(cfg)
    state[_RECORD] = record
