"""The phase plan: the ordered semantic phases of an instruction (docs/architecture.md, Contracts).

``PhasePlan.to_dict()`` is exactly what ``rivervln decompose`` prints and what the dataset stores as
ground truth; ``PhasePlan.from_dict`` validates a plan from anywhere (a file, an LLM) and raises
:class:`PlanFormatError` naming what is wrong.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from enum import Enum

from rivervln.config import quoted, quoted_keys
from rivervln.errors import RiverVLNError
from rivervln.world.categories import CATEGORIES, COLORS


class Phase(str, Enum):
    """The paper's seven phases, the one home of their names. str-valued: ``Phase.SEARCH == "search"``,
    and JSON, ``str()`` and f-strings give the name as the plan schema spells it."""

    SEARCH = "search"
    APPROACH = "approach"
    MANEUVER = "maneuver"
    PASS = "pass"
    STOP = "stop"
    STOP_BEFORE = "stop-before-target"
    STOP_NEAR = "stop-near-target"

    __str__ = str.__str__
    __format__ = str.__format__

    @property
    def is_terminal(self) -> bool:
        """A stop phase: the plan's last, where the vessel comes to rest."""
        return self in (Phase.STOP, Phase.STOP_BEFORE, Phase.STOP_NEAR)


PHASES: tuple[str, ...] = tuple(p.value for p in Phase)  # in the policy's phase-embedding order
TERMINAL_PHASES = frozenset(p.value for p in Phase if p.is_terminal)
SIDES = ("left", "middle", "right")
DIRECTIONS = ("left", "right")
RELATIONS = ("before", "after", "beside", "near")
ATTRIBUTE_KEYS = ("color", "side", "direction", "ordinal", "count", "relation")
MAX_ORDINAL = 100  # an ordinal or count past this names no landmark of a route (routes hold a few dozen)


class PlanFormatError(RiverVLNError, ValueError):
    """A phase plan does not follow the schema (unknown phase, category, attribute or value)."""


@dataclass(frozen=True)
class PlanStep:
    """One phase: its name, the category it is about (None only for a bare stop or a free maneuver),
    and the instruction's attributes for that target."""

    phase: str
    target: str | None
    attributes: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "phase", str(self.phase))  # a Phase is stored as its plain name

    def to_dict(self) -> dict:
        return {"phase": self.phase, "target": self.target, "attributes": dict(self.attributes)}


@dataclass(frozen=True)
class PhasePlan:
    instruction: str
    phases: tuple[PlanStep, ...]

    def to_dict(self) -> dict:
        return {"instruction": self.instruction, "phases": [p.to_dict() for p in self.phases]}

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @property
    def names(self) -> list[str]:
        return [p.phase for p in self.phases]

    @classmethod
    def from_dict(cls, data: dict) -> PhasePlan:
        if not isinstance(data, dict) or "phases" not in data:
            raise PlanFormatError("a phase plan is an object with 'instruction' and 'phases'")
        unknown = sorted(set(data) - {"instruction", "phases"})
        if unknown:
            raise PlanFormatError(f"unknown key(s) {unknown} in a phase plan")
        if not isinstance(data["phases"], list) or not data["phases"]:
            raise PlanFormatError("'phases' must be a non-empty list")
        steps = tuple(_step(i, s) for i, s in enumerate(data["phases"]))
        plan = cls(str(data.get("instruction", "")), steps)
        plan.validate()
        return plan

    def validate(self) -> None:
        """Check the ordering rules: every phase but the last is non-terminal, the last is terminal."""
        if not self.phases:
            raise PlanFormatError("a plan needs at least one phase")
        for i, step in enumerate(self.phases[:-1]):
            if step.phase in TERMINAL_PHASES:
                raise PlanFormatError(f"phase {i} ({step.phase}) is a stop but is not the last phase")
        if self.phases[-1].phase not in TERMINAL_PHASES:
            raise PlanFormatError(f"the last phase must be a stop phase, not {self.phases[-1].phase!r}")


def _step(i: int, s) -> PlanStep:
    if not isinstance(s, dict):
        raise PlanFormatError(f"phase {i} must be an object")
    unknown = sorted(set(s) - {"phase", "target", "attributes"})
    if unknown:
        raise PlanFormatError(f"phase {i}: unknown key(s) {quoted_keys(unknown)}")
    phase, target, attrs = s.get("phase"), s.get("target"), s.get("attributes") or {}
    if phase not in PHASES:
        raise PlanFormatError(f"phase {i}: {quoted(phase)} is not one of {list(PHASES)}")
    if target is not None and target not in CATEGORIES:
        raise PlanFormatError(f"phase {i}: target {quoted(target)} is not one of the 16 categories")
    if target is None and phase not in (Phase.STOP, Phase.MANEUVER):
        raise PlanFormatError(f"phase {i}: a {phase} phase needs a target")
    if not isinstance(attrs, dict):
        raise PlanFormatError(f"phase {i}: attributes must be an object")
    for key, value in attrs.items():
        if key not in ATTRIBUTE_KEYS:
            raise PlanFormatError(f"phase {i}: unknown attribute {key!r}; expected one of {list(ATTRIBUTE_KEYS)}")
        allowed = {"color": COLORS, "side": SIDES, "direction": DIRECTIONS, "relation": RELATIONS}.get(key)
        if allowed is not None and value not in allowed:
            raise PlanFormatError(f"phase {i}: {key}={quoted(value)} is not one of {list(allowed)}")
        if key in ("ordinal", "count") and (type(value) is not int or not 1 <= value <= MAX_ORDINAL):
            raise PlanFormatError(f"phase {i}: {key} must be a whole number in [1, {MAX_ORDINAL}], got {quoted(value)}")
    return PlanStep(phase, target, dict(attrs))


def steps_for_goal(goal_phase: str, target: str | None, attributes: dict) -> list[PlanStep]:
    """The rule of the paper: a targeted sub-goal becomes search → approach → goal phase; a bare stop is
    one ``stop`` phase (and a maneuver with no target is just the maneuver)."""
    if target is None:
        return [PlanStep(goal_phase, None, dict(attributes))]
    return [PlanStep(Phase.SEARCH.value, target, dict(attributes)),
            PlanStep(Phase.APPROACH.value, target, dict(attributes)), PlanStep(goal_phase, target, dict(attributes))]
