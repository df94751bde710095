"""The one registry of learned methods (LeRobot-style: a configuration, a model class, a processor).

Every row of the paper's Tables I and III is one :class:`MethodSpec`: its name (the CLI's spelling),
its table label, the :class:`PolicyConfig` preset (the ablations are switches of PGT-NAV), the model
class that preset builds, and whether it tracks the phase explicitly (Table III's SCR column). The
CLI's choices, training, the offline and closed-loop evaluations and the benchmarks read it; it
imports no torch, so the CLI can list the methods cheaply.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from rivervln.errors import ConfigError
from rivervln.policies.configuration import PolicyConfig


@dataclass(frozen=True)
class MethodSpec:
    name: str
    label: str
    preset: dict = field(default_factory=dict)
    phase_aware: bool = False

    def config(self, **overrides) -> PolicyConfig:
        cfg = dataclasses.replace(PolicyConfig(), **(self.preset | overrides))
        cfg.validate()
        return cfg

    def model_class(self, cfg: PolicyConfig | None = None) -> type:
        from rivervln.policies.modeling import MODEL_CLASSES  # torch only for those who build models

        return MODEL_CLASSES[(cfg or self.config()).kind]


_BASELINE = {"use_phase": False, "use_grounding": False}
METHODS: dict[str, MethodSpec] = {m.name: m for m in (
    MethodSpec("gnm-style", "GNM-style", {"kind": "gnm-style", **_BASELINE}),
    MethodSpec("vint-style", "ViNT-style", {"kind": "vint-style", **_BASELINE}),
    MethodSpec("no-phase", "w/o Phase", {"use_phase": False}),
    MethodSpec("no-temporal", "w/o Temporal", {"history": 1}, phase_aware=True),
    MethodSpec("no-grounding", "w/o Grounding", {"use_grounding": False}, phase_aware=True),
    MethodSpec("pgt-nav", "PGT-NAV", {}, phase_aware=True),
)}
METHOD_NAMES = tuple(METHODS)  # in the paper's table order


def method(name: str) -> MethodSpec:
    if name not in METHODS:
        raise ConfigError(f"unknown method {name!r}; choose one of {list(METHODS)}")
    return METHODS[name]


def method_of(cfg: PolicyConfig) -> str | None:
    """The registered method whose preset is exactly ``cfg`` (model size overrides aside), or None."""
    shape = {"kind": cfg.kind, "use_phase": cfg.use_phase, "use_grounding": cfg.use_grounding,
             "history_one": cfg.history == 1}
    for m in METHODS.values():
        ref = m.config()
        if shape == {"kind": ref.kind, "use_phase": ref.use_phase, "use_grounding": ref.use_grounding,
                     "history_one": ref.history == 1}:
            return m.name
    return None
