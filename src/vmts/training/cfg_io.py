"""Rebuild config dataclasses from the plain dicts stored in checkpoints and config.json."""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, TypeVar

from vmts.errors import ConfigError

T = TypeVar("T")


def from_dict(cls: type[T], data: dict[str, Any]) -> T:
    """Construct dataclass ``cls`` from ``data``, recursing into nested dataclasses.

    Keys unknown to ``cls`` raise ``ValueError`` naming them; missing keys keep their defaults.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"expected a dict for {cls.__name__}, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(typing.cast(Any, cls))}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"unknown {cls.__name__} fields {unknown}")
    kwargs = {}
    for name, value in data.items():
        hint = hints[name]
        if dataclasses.is_dataclass(hint) and isinstance(value, dict):
            value = from_dict(hint, value)  # type: ignore[arg-type]
        elif _is_tuple(hint) and isinstance(value, list | tuple):
            value = _to_tuple(value)
        kwargs[name] = value
    return cls(**kwargs)


def _is_tuple(hint: object) -> bool:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_is_tuple(a) for a in typing.get_args(hint))
    return origin is tuple


def _to_tuple(value: list | tuple) -> tuple:
    return tuple(_to_tuple(v) if isinstance(v, list | tuple) else v for v in value)
