"""Typed-config helpers: strict construction from plain dicts (unknown keys are errors)."""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any, TypeVar

from rivervln.errors import ConfigError

T = TypeVar("T")


def from_dict(cls: type[T], data: dict[str, Any] | None, *, where: str | None = None) -> T:
    """Build dataclass ``cls`` from ``data``; keys it does not have raise :class:`ConfigError`."""
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__}: expected a dict of its keys; got {type(data).__name__}")
    data = dict(data or {})
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - names)
    if unknown:
        label = where or cls.__name__
        raise ConfigError(f"{label}: unknown key(s) {unknown}; known keys are {sorted(names)}")
    missing = [f.name for f in dataclasses.fields(cls) if f.name not in data  # type: ignore[arg-type]
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ConfigError(f"{where or cls.__name__}: lacks {missing}")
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


def check_ranges(config: Any, bounds: dict[str, tuple[float, float]], flags: tuple[str, ...] = (),
                 integers: tuple[str, ...] = (), where: str | None = None) -> None:
    """Each field of dataclass ``config`` named in ``bounds`` a real number (an int or a float, never a
    flag or text), finite and within its closed ``(low, high)``; those in ``integers`` whole numbers, those
    in ``flags`` True or False. :class:`ConfigError` names the first that is not (NaN, an infinity, a
    negative or zero interval would run a loop that never ends or whose numbers mean nothing)."""
    label = where or type(config).__name__
    for name, (low, high) in bounds.items():
        value = getattr(config, name)
        kind = numbers.Integral if name in integers else numbers.Real
        if isinstance(value, bool) or not isinstance(value, kind) or not math.isfinite(value) \
                or not low <= value <= high:
            what = "a whole number" if name in integers else "a finite number"
            raise ConfigError(f"{label}: {name} must be {what} in [{low:g}, {high:g}]; got {value!r:.40}")
    for name in flags:
        if not isinstance(getattr(config, name), bool):
            raise ConfigError(f"{label}: {name} must be true or false; got {getattr(config, name)!r:.40}")
