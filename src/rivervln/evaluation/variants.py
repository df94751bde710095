"""Evaluation variants: a registered method's checkpoint run with one execution setting changed.

``pgt-nav-learned-stop`` is PGT-NAV with the terminal goal off: its report carries no target fix and
no bare-stop distance, so the stop point comes from the policy's own predictions (DESIGN.md §8). Tables
II and III report it beside PGT-NAV, so the execution layer's share of the result stays visible.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Variant:
    name: str
    base: str  # the registered method whose checkpoint it runs
    label: str
    agent_options: dict  # keyword arguments of PolicyAgent


VARIANTS: dict[str, Variant] = {v.name: v for v in (
    Variant("pgt-nav-learned-stop", "pgt-nav", "PGT-NAV, learned stop", {"terminal_goal": False}),
)}
