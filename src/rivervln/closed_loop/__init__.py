"""Closed loop: receding-horizon execution of a trained policy, scenarios, and the Gymnasium env."""

from rivervln.closed_loop.agent import PolicyAgent
from rivervln.closed_loop.episodes import EpisodeSpec, Scenario, episode_specs, test_unseen_specs
from rivervln.closed_loop.runner import ClosedLoopConfig, ClosedLoopSession, EpisodeResult, Observation, run_episode

__all__ = ["ClosedLoopConfig", "ClosedLoopSession", "EpisodeResult", "EpisodeSpec", "Observation", "PolicyAgent",
           "RiverVLNEnv", "Scenario", "episode_specs", "run_episode", "test_unseen_specs"]


def __getattr__(name: str):
    if name == "RiverVLNEnv":  # gymnasium is imported only by those who ask for the env
        from rivervln.closed_loop.env import RiverVLNEnv

        return RiverVLNEnv
    raise AttributeError(name)
