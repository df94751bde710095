"""The one registry of learned methods (LeRobot-style), filled by decorators.

Every row of the paper's Tables I and III is one :class:`MethodSpec`: its name (the CLI's spelling),
its table label, the :class:`PolicyConfig` preset (the ablations are presets of PGT-NAV), its place
in the paper's tables, and whether it tracks the phase explicitly (Table III's SCR column). Each
family package registers its presets with :func:`register_method` in its ``configuration_*.py``
(imported by :mod:`rivervln.policies`, so the registry is full once anything of the package is
imported), its model class with :func:`register_model` in ``modeling_*.py`` and its processor with
:func:`register_processor` in ``processor_*.py`` (both imported by :mod:`rivervln.policies.modeling`,
the torch side). This module imports no torch, so the CLI can list the methods cheaply.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

from rivervln.errors import ConfigError
from rivervln.policies.configuration import MODEL_KINDS, PolicyConfig


@dataclass(frozen=True)
class MethodSpec:
    name: str
    label: str
    preset: dict = field(default_factory=dict)
    phase_aware: bool = False
    row: int = 0  # its place in the paper's Tables I and III

    def config(self, **overrides) -> PolicyConfig:
        cfg = dataclasses.replace(PolicyConfig(), **(self.preset | overrides))
        cfg.validate()
        return cfg


METHODS: dict[str, MethodSpec] = {}  # in the paper's table order
MODEL_CLASSES: dict[str, type] = {}  # PolicyConfig.kind -> its torch module class
PROCESSORS: dict[str, type] = {}  # PolicyConfig.kind -> its processor class


def register_method(name: str, label: str, row: int, phase_aware: bool = False) -> Callable:
    """Decorator of a preset function (no arguments, returns PolicyConfig overrides): registers the
    method ``name`` with its table ``label`` at table ``row``."""
    def register(preset: Callable[[], dict]) -> Callable[[], dict]:
        if name in METHODS:
            raise ConfigError(f"method {name!r} is registered twice")
        spec = MethodSpec(name, label, preset(), phase_aware, row)
        spec.config()  # a preset that does not validate is a bug of its family
        ordered = sorted([*METHODS.values(), spec], key=lambda m: m.row)
        METHODS.clear()
        METHODS.update((m.name, m) for m in ordered)
        return preset
    return register


def _register_kind(table: dict[str, type], what: str, kind: str) -> Callable[[type], type]:
    if kind not in MODEL_KINDS:
        raise ConfigError(f"{what} for unknown policy kind {kind!r}; kinds are {MODEL_KINDS}")

    def register(cls: type) -> type:
        if kind in table:
            raise ConfigError(f"a {what} for policy kind {kind!r} is registered twice")
        table[kind] = cls
        return cls
    return register


def register_model(kind: str) -> Callable[[type], type]:
    """Class decorator: the torch module built for configs of ``kind``, as ``cls(cfg, stats)``."""
    return _register_kind(MODEL_CLASSES, "model", kind)


def register_processor(kind: str) -> Callable[[type], type]:
    """Class decorator: the processor (perception -> inputs) of configs of ``kind``, as ``cls(cfg)``."""
    return _register_kind(PROCESSORS, "processor", kind)


def __getattr__(name: str):
    if name == "METHOD_NAMES":  # computed on use: the families register after this module loads
        return tuple(METHODS)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def method(name: str) -> MethodSpec:
    if name not in METHODS:
        raise ConfigError(f"unknown method {name!r}; choose one of {list(METHODS)}")
    return METHODS[name]


def config_of(name: str, **overrides) -> PolicyConfig:
    """The configuration of method ``name`` (one row of the paper's Table I) with ``overrides``."""
    return method(name).config(**overrides)


def method_of(cfg: PolicyConfig) -> str | None:
    """The registered method whose switches ``cfg`` has (its kind, phase and grounding tokens, and a history
    of one or more), or None; sizes, the target fix and other options of a preset do not tell methods apart."""
    shape = {"kind": cfg.kind, "use_phase": cfg.use_phase, "use_grounding": cfg.use_grounding,
             "history_one": cfg.history == 1}
    for m in METHODS.values():
        ref = m.config()
        if shape == {"kind": ref.kind, "use_phase": ref.use_phase, "use_grounding": ref.use_grounding,
                     "history_one": ref.history == 1}:
            return m.name
    return None


def model_class(kind: str) -> type:
    """The registered model class of ``kind`` (import :mod:`rivervln.policies.modeling` first)."""
    if kind not in MODEL_CLASSES:
        raise ConfigError(f"no model registered for policy kind {kind!r}; import rivervln.policies.modeling")
    return MODEL_CLASSES[kind]


def processor_class(kind: str) -> type:
    if kind not in PROCESSORS:
        raise ConfigError(f"no processor registered for policy kind {kind!r}; import rivervln.policies.modeling")
    return PROCESSORS[kind]
