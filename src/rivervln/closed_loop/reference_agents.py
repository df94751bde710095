"""Privileged agents that drive from the route's ground truth: the ceiling and a blind bias.

- :class:`ExpertAgent` returns the clean expert's corrective intent from the *current* state
  (:class:`rivervln.tasks.intent.ReferenceIntent`): rejoin the reference through the instructed
  opening, gate or branch, and stop where the route stops. It is the ceiling row of Tables II-III
  and the labeller of demonstrations.
- :class:`AlwaysLeftAgent` drives as well as the expert but ignores the instruction's choices: it
  takes the leftmost opening of every bridge whose opening is named, and the left branch at the fork.
  With the instructed sides balanced, it should succeed on no more than about half of those choices.
"""

from __future__ import annotations

import numpy as np

from rivervln.closed_loop.agent import AgentReport, Observation, StraightAgent
from rivervln.closed_loop.episodes import Scenario
from rivervln.errors import CallOrderError
from rivervln.tasks.features import fork_on, openings_of
from rivervln.tasks.intent import ReferenceIntent
from rivervln.tasks.plan import PhasePlan
from rivervln.tasks.route import route_path
from rivervln.world import World

OPENING_HOLD = 8.0  # m either side of a bridge's plane where the always-left path runs at the left opening
OPENING_RAMP = 20.0  # m over which it moves there from the reference and back
LEAF_MARGIN = 12.0  # m short of a leaf's end the always-left path stops at the latest


class ExpertAgent:
    """The expert's intent from wherever the vessel is, along ``reference_xy`` (N, 2), world frame."""

    def __init__(self, reference_xy):
        self.intent = ReferenceIntent(reference_xy)
        self._s: float | None = None
        self._pose: np.ndarray | None = None

    @classmethod
    def for_scenario(cls, scenario: Scenario) -> ExpertAgent:
        return cls(scenario.reference_path)

    def reset(self, instruction: str, plan: PhasePlan) -> None:
        self._s, self._pose = None, None

    def observe(self, obs: Observation) -> None:
        self._pose = np.asarray(obs.pose, float)

    def act(self) -> np.ndarray:
        if self._pose is None:
            raise CallOrderError("act() before the first observe(): observe the first frame, then decide")
        inc, self._s = self.intent.increments(self._pose, self._s)
        return inc

    def report(self) -> AgentReport:
        return AgentReport()


class AlwaysLeftAgent(ExpertAgent):
    @classmethod
    def for_scenario(cls, scenario: Scenario) -> AlwaysLeftAgent:
        return cls(always_left_path(scenario.world, scenario.route, scenario.reference_path))


def always_left_path(world: World, route, reference_xy) -> np.ndarray:
    """The reference with every named bridge opening moved to the leftmost one and, where the route
    turns right at its fork, the left branch's centerline from the junction instead (world frame, m)."""
    path = route_path(world, route.leaf)
    s, d = path.project(np.asarray(reference_xy, float)[:, :2])
    for g in route.subgoals:
        if g.kind != "pass_opening":
            continue
        left = openings_of(world, world.object(world.object(g.target_id).parent))[0]
        near = np.clip((OPENING_HOLD + OPENING_RAMP - np.abs(s - g.s)) / OPENING_RAMP, 0.0, 1.0)
        d = d + near * (left.d - g.d)
    pts = path.point_at(s, d)
    fork = fork_on(world, route.leaf)
    if fork is None or fork[1] == "left" or not any(g.kind == "turn" for g in route.subgoals):
        return pts
    s_fork = fork[0]
    other = route_path(world, _leftmost_leaf(world, world.lineage(route.leaf)[0]))
    end = min(float(s[-1]), other.length - LEAF_MARGIN)  # as far past the junction as the route stops
    tail = other.points[(other.s >= s_fork) & (other.s <= end)]
    return np.vstack([pts[s < s_fork], tail, other.point_at(end, 0.0)[None]])


def _leftmost_leaf(world: World, branch_id: int) -> int:
    while True:
        children = [b for b in world.branches if b.parent == branch_id]
        if not children:
            return branch_id
        branch_id = next((b.id for b in children if b.side == "left"), children[0].id)


def straight_agent(scenario: Scenario) -> StraightAgent:
    return StraightAgent()


# Agents that need no checkpoint, by the name `rivervln eval closed-loop --methods` knows them by.
SCENARIO_AGENTS = {"straight": straight_agent, "always-left": AlwaysLeftAgent.for_scenario,
                   "expert": ExpertAgent.for_scenario}
SCENARIO_AGENT_LABELS = {"straight": "Straight (floor)", "always-left": "Always-left (floor)",
                         "expert": "Expert (ceiling)"}
