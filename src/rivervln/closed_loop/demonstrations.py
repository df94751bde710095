"""DAgger's data (Ross, Gordon and Bagnell, AISTATS 2011): the learner drives, the expert labels.

A :class:`MixtureAgent` drives one closed-loop episode with the learner's decisions, or, with
probability ``beta`` per decision (the β-mixture of DAgger's early rounds), the expert's. The states
it visits become a route of the RiverVLN dataset format (:func:`rivervln.data.episode.write_route`):
frames every metre, re-rendered with a seeded appearance and labelled by the phase oracle, and the
route's reference path, from which the loader computes every frame's targets as the clean expert's
intent from that frame's state (:class:`rivervln.tasks.intent.ReferenceIntent`). The route records its
``source`` (round, β, the learner's checkpoint, the outcome).

A learner that wanders far from the reference (into the wrong branch, round a spit) reaches states
where "back to the reference" would cut across land: the rollout's states are kept only up to the
first one more than ``MAX_OFFSET`` m off the reference.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from rivervln.closed_loop.agent import Agent, AgentReport, Observation
from rivervln.closed_loop.episodes import Scenario
from rivervln.closed_loop.record import EpisodeRecord
from rivervln.closed_loop.runner import ClosedLoopConfig, run_episode
from rivervln.data.episode import write_route
from rivervln.sensors import Renderer
from rivervln.tasks.intent import ReferenceIntent
from rivervln.vessel import Trajectory

MAX_OFFSET = 10.0  # m off the reference beyond which a rollout's states are not kept
MIN_TRAVEL = 8.0  # m; a rollout that keeps less travel than this writes no route


class MixtureAgent:
    """The learner ``policy`` and the ``expert`` both observe everything; each decision is the
    expert's with probability ``beta`` (seeded ``rng``), else the learner's. Reports are the learner's."""

    def __init__(self, policy: Agent, expert: Agent, beta: float, rng: np.random.Generator):
        if not 0.0 <= beta <= 1.0:
            raise ValueError(f"beta must be in [0, 1]; got {beta}")
        self.policy, self.expert, self.beta, self.rng = policy, expert, float(beta), rng
        self.expert_decisions = self.decisions = 0

    def reset(self, instruction: str, plan) -> None:
        self.policy.reset(instruction, plan)
        self.expert.reset(instruction, plan)

    def observe(self, obs: Observation) -> None:
        self.policy.observe(obs)
        self.expert.observe(obs)

    def act(self) -> np.ndarray:
        self.decisions += 1
        expert = self.expert.act()  # every decision, so the expert's progress along the reference stays current
        if self.beta > 0 and self.rng.random() < self.beta:
            self.expert_decisions += 1
            return expert
        return self.policy.act()

    def report(self) -> AgentReport:
        return self.policy.report()


@dataclass(frozen=True)
class Rollout:
    """The visited states (10 Hz, vessel.STATE_COLUMNS), the episode's end and the mixture's use."""

    trajectory: Trajectory
    record: EpisodeRecord  # the evaluator's episode record
    expert_share: float
    kept_s: float  # s of the episode kept (up to MAX_OFFSET off the reference)

    @property
    def outcome(self) -> str | None:
        return self.record.outcome.reason


def rollout(scenario: Scenario, agent: MixtureAgent, renderer: Renderer,
            config: ClosedLoopConfig | None = None) -> Rollout:
    """Drive ``scenario`` with ``agent`` (the rule decomposer's plan, as in evaluation); the visited
    states are the record's 10 Hz trajectory."""
    record = run_episode(scenario, agent, renderer, config).episode
    rows = record.trajectory  # x, y, yaw, u, v, r, t
    rows = rows[:_within_reach(rows[:, :2], scenario.reference_path)]
    states = np.column_stack([rows[:, :6], np.zeros((len(rows), 2)), rows[:, 6]])
    return Rollout(Trajectory(states), record, agent.expert_decisions / max(agent.decisions, 1),
                   float(rows[-1, 6] - rows[0, 6]))


def _within_reach(xy: np.ndarray, reference_xy: np.ndarray) -> int:
    """How many leading states stay within MAX_OFFSET m of the reference (progress carried along)."""
    intent = ReferenceIntent(reference_xy)
    s = None
    for i in range(0, len(xy), 10):  # every 0.5 s
        s, d = intent.project(xy[i], s)
        if abs(d) > MAX_OFFSET:
            return max(i, 1)
    return len(xy)


def write_rollout(root, route_id: str, scenario: Scenario, result: Rollout, appearance_seed: int,
                  renderer: Renderer, source: dict) -> dict | None:
    """The rollout as a route of the dataset at ``root`` (None when it kept less than MIN_TRAVEL m)."""
    if result.trajectory.distance_travelled() < MIN_TRAVEL:
        return None
    spec = asdict(scenario.spec.route)
    return write_route(root, route_id, spec, scenario.world, scenario.route, scenario.plans, result.trajectory,
                       scenario.reference_path, scenario.expert.current_speed, appearance_seed, renderer,
                       source | {"outcome": result.outcome, "expert_share": round(result.expert_share, 4),
                                 "kept_s": round(result.kept_s, 2)})
