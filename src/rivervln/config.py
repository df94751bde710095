"""Typed-config helpers: strict construction from plain dicts (unknown keys are errors)."""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any, TypeVar

from rivervln.errors import ConfigError

T = TypeVar("T")

QUOTE_LIMIT = 40  # characters of a bad value an error message quotes (a 400-digit number was echoed whole)


def quoted(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)`` for an error message: at most ``limit`` characters of it, then how long it was (the
    one place every message that names a bad value of an input cuts it)."""
    try:
        text = repr(value)
    except ValueError:  # an int past Python's digit limit for str()
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1:,} digits"
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text):,} characters)"


def quoted_keys(keys: list) -> str:
    """Keys an input should not have, for a message: each :func:`quoted`, at most eight of them."""
    shown = ", ".join(quoted(k) for k in keys[:8])
    return f"[{shown}{f', and {len(keys) - 8:,} more' if len(keys) > 8 else ''}]"


def from_dict(cls: type[T], data: dict[str, Any] | None, *, where: str | None = None) -> T:
    """Build dataclass ``cls`` from ``data``; keys it does not have raise :class:`ConfigError`."""
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__}: expected a dict of its keys; got {type(data).__name__}")
    data = dict(data or {})
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - names)
    if unknown:
        label = where or cls.__name__
        raise ConfigError(f"{label}: unknown key(s) {quoted_keys(unknown)}; known keys are {sorted(names)}")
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
        if isinstance(value, bool) or not isinstance(value, kind) or not _finite_within(value, low, high):
            what = "a whole number" if name in integers else "a finite number"
            raise ConfigError(f"{label}: {name} must be {what} in [{low:g}, {high:g}]; got {quoted(value)}")
    for name in flags:
        if not isinstance(getattr(config, name), bool):
            raise ConfigError(f"{label}: {name} must be true or false; got {quoted(getattr(config, name))}")


def _finite_within(value: numbers.Real, low: float, high: float) -> bool:
    """``value`` finite and in [low, high]; an integer too large for a float (JSON allows 10**400) is out of
    range, never an ``OverflowError``."""
    try:
        return (isinstance(value, numbers.Integral) or math.isfinite(value)) and low <= value <= high
    except (OverflowError, TypeError, ValueError):
        return False
