"""DAgger's rollouts as independent jobs on the closed-loop evaluation's workers (``map_jobs``: one
renderer and text encoder per process, each checkpoint's backbone and model loaded once). A job is a
pure function of its spec, round, β and learner: the same inputs write the same route; a route already
written is not rolled out again (resumable)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rivervln.closed_loop import Scenario
from rivervln.closed_loop.demonstrations import MixtureAgent, rollout, write_rollout
from rivervln.closed_loop.episodes import EpisodeSpec
from rivervln.closed_loop.reference_agents import ExpertAgent
from rivervln.data.episode import built_route_meta
from rivervln.data.format import DatasetFormatError
from rivervln.evaluation.closed_loop_jobs import learned_agent, map_jobs, worker_tools
from rivervln.evaluation.closed_loop_metrics import episode_metrics


@dataclass(frozen=True)
class RolloutJob:
    learner: str  # checkpoint directory
    spec: EpisodeSpec
    route_id: str
    beta: float
    round: int
    root: str  # the round's dataset directory


def run_job(job: RolloutJob) -> dict | None:
    """One rollout written as a route; its summary with ``success``, or None if too short to keep."""
    done = Path(job.root) / "routes" / job.route_id / "episode.json"
    if done.exists():
        meta = built_route_meta(done.parent)
        source = meta.get("source")
        if not isinstance(source, dict) or not isinstance(source.get("success"), bool):
            raise DatasetFormatError(f"{done} records no rollout success; delete {done.parent} to roll it out again")
        return meta["summary"] | {"success": source["success"]}
    tools = worker_tools()
    scenario = Scenario(job.spec)
    seed = [job.round, job.spec.route.seed, job.spec.route.index, job.spec.trial]
    agent = MixtureAgent(learned_agent(job.learner, tools), ExpertAgent.for_scenario(scenario), job.beta,
                         np.random.default_rng(seed + [29]))
    result = rollout(scenario, agent, tools["renderer"])
    success = bool(episode_metrics(result.record)["success"])
    summary = write_rollout(Path(job.root), job.route_id, scenario, result,
                            int(np.random.default_rng(seed + [31]).integers(2**31 - 1)), tools["renderer"],
                            {"kind": "dagger", "round": job.round, "beta": job.beta, "learner": job.learner,
                             "episode": job.spec.to_dict(), "success": success})
    return None if summary is None else summary | {"success": success}


def run_rollouts(jobs: list[RolloutJob], workers: int):
    """Summaries (or None) in job order, ``workers`` processes (1: in this process)."""
    yield from map_jobs(run_job, jobs, workers)
