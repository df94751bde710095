"""Closed loop: the Agent seam, receding-horizon execution, scenarios, the evaluator's probe, and the
Gymnasium env."""

from rivervln.closed_loop.agent import Agent, AgentReport, Observation, StraightAgent
from rivervln.closed_loop.episodes import EpisodeSpec, Scenario, episode_specs, test_unseen_specs
from rivervln.closed_loop.policy_agent import PolicyAgent
from rivervln.closed_loop.record import EpisodeRecord, Outcome
from rivervln.closed_loop.reference_agents import SCENARIO_AGENTS, AlwaysLeftAgent, ExpertAgent
from rivervln.closed_loop.runner import ClosedLoopConfig, ClosedLoopSession, EpisodeResult, PartTimes, run_episode

__all__ = ["SCENARIO_AGENTS", "Agent", "AgentReport", "AlwaysLeftAgent", "ClosedLoopConfig", "ClosedLoopSession",
           "EpisodeRecord", "EpisodeResult", "EpisodeSpec", "ExpertAgent", "Observation", "Outcome", "PartTimes",
           "PolicyAgent", "RiverVLNEnv", "Scenario", "StraightAgent", "episode_specs", "run_episode",
           "test_unseen_specs"]


def __getattr__(name: str):
    if name == "RiverVLNEnv":  # gymnasium is imported only by those who ask for the env
        from rivervln.closed_loop.env import RiverVLNEnv

        return RiverVLNEnv
    raise AttributeError(name)
