"""Closed loop: receding-horizon execution of a trained policy, scenarios, and the Gymnasium env."""

from rivervln.closed_loop.agent import PolicyAgent
from rivervln.closed_loop.episodes import EpisodeSpec, Scenario, episode_specs, test_unseen_specs
from rivervln.closed_loop.runner import ClosedLoopConfig, EpisodeResult, run_episode

__all__ = ["ClosedLoopConfig", "EpisodeResult", "EpisodeSpec", "PolicyAgent", "Scenario", "episode_specs",
           "run_episode", "test_unseen_specs"]
