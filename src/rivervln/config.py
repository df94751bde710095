"""Typed-config helpers: strict construction from plain dicts (unknown keys are errors)."""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

from rivervln.errors import ConfigError

T = TypeVar("T")


def from_dict(cls: type[T], data: dict[str, Any] | None, *, where: str | None = None) -> T:
    """Build dataclass ``cls`` from ``data``; keys it does not have raise :class:`ConfigError`."""
    data = dict(data or {})
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - names)
    if unknown:
        label = where or cls.__name__
        raise ConfigError(f"{label}: unknown key(s) {unknown}; known keys are {sorted(names)}")
    return cls(**data)


def override(config: T, **changes: Any) -> T:
    """A copy of dataclass ``config`` with ``changes``; unknown names raise :class:`ConfigError`."""
    names = {f.name for f in dataclasses.fields(config)}  # type: ignore[arg-type]
    unknown = sorted(set(changes) - names)
    if unknown:
        raise ConfigError(
            f"{type(config).__name__}: unknown option(s) {unknown}; known options are {sorted(names)}"
        )
    return dataclasses.replace(config, **changes)  # type: ignore[type-var]
