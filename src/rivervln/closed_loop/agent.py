"""The Agent seam: what every closed-loop agent is, and what it is given.

The session emits sensor outputs only (:class:`Observation`: the camera frame, the vessel's pose,
the detector's detections, the time); an :class:`Agent` turns them into six body-frame SE(2)
increments (dx m, dy m, dyaw rad; REP-103: x forward, y left, yaw counter-clockwise) from the newest
observation's pose. The learned policy, the privileged expert (the ceiling), a straight-ahead floor
and any user's agent are run and scored by the same loop.

An agent that tracks its own phase and grounding says so in :meth:`Agent.report` (the evaluator
scores P-Acc and G-Acc from it, and the executor slows into a stop in a stop phase); the others
report nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from rivervln.perception.onboard import AgentReport
from rivervln.planning.terminal import NO_STOP, TerminalIntent
from rivervln.sensors import Detection
from rivervln.tasks.intent import HORIZON
from rivervln.tasks.plan import TERMINAL_PHASES, PhasePlan
from rivervln.world.categories import IN_WATER_CATEGORIES


@dataclass
class Observation:
    """One observation, taken every ``frame_spacing`` m of travel: ``rgb`` (H, W, 3) uint8 after the
    dataset's JPEG pipeline, ``pose`` world (x m, y m, yaw rad), ``detections`` of the simulated
    detector on that frame, ``t`` the episode time (s), ``fork_ahead`` the chart's distance (m along
    the channel) to the next fork downstream (inf: none; None: no chart) and ``channel_offset`` the
    signed lateral offset (m, + left) from the nearest channel centreline and ``channel_s`` the
    channel coordinate there (m along the centrelines from the network's source, downstream), all
    from :class:`rivervln.world.chart.ForkChart` (None: no chart)."""

    rgb: np.ndarray
    pose: np.ndarray
    detections: list[Detection] = field(default_factory=list)
    t: float = 0.0
    fork_ahead: float | None = None
    channel_offset: float | None = None
    channel_s: float | None = None


def terminal_intent(report: AgentReport) -> TerminalIntent:
    """The executor's view of an agent's report: its stop phase (none outside one), its fix of the
    stop's target (world) and a bare stop's expected distance, where it reports them."""
    if report.phase not in TERMINAL_PHASES:
        return NO_STOP if report.phase is None else TerminalIntent(phase_aware=True)
    fix = report.fix
    return TerminalIntent(report.phase, None if fix is None else fix.world, report.stop_in, phase_aware=True,
                          in_water=report.target in IN_WATER_CATEGORIES)


@runtime_checkable
class Agent(Protocol):
    def reset(self, instruction: str, plan: PhasePlan) -> None:
        """A new episode: the instruction and the plan decomposed from it."""

    def observe(self, obs: Observation) -> None:
        """Take one observation (in order, one per metre of travel)."""

    def act(self) -> np.ndarray:
        """(HORIZON, 3) body-frame increments from the newest observation's pose."""

    def report(self) -> AgentReport:
        """The agent's phase and grounding after its latest observation (empty if it has none)."""


class StraightAgent:
    """The floor: six 1 m steps straight ahead, whatever it sees or is told."""

    def reset(self, instruction: str, plan: PhasePlan) -> None:
        pass

    def observe(self, obs: Observation) -> None:
        pass

    def act(self) -> np.ndarray:
        return np.tile([1.0, 0.0, 0.0], (HORIZON, 1))

    def report(self) -> AgentReport:
        return AgentReport()
