"""DAgger's rollouts as independent jobs in worker processes (one renderer, backbone, text encoder and
learner per process). A job is a pure function of its spec, round, β and learner: the same inputs
write the same route; a route already written is not rolled out again (resumable)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rivervln.closed_loop import PolicyAgent, Scenario
from rivervln.closed_loop.demonstrations import MixtureAgent, rollout, write_rollout
from rivervln.closed_loop.episodes import EpisodeSpec
from rivervln.closed_loop.reference_agents import ExpertAgent
from rivervln.evaluation.closed_loop_eval import checkpoint_backbone, load_method
from rivervln.evaluation.closed_loop_metrics import episode_metrics


@dataclass(frozen=True)
class RolloutJob:
    learner: str  # checkpoint directory
    spec: EpisodeSpec
    route_id: str
    beta: float
    round: int
    root: str  # the round's dataset directory


_TOOLS: dict = {}


def _init(threads: int) -> None:
    import torch

    torch.set_num_threads(threads)


def run_job(job: RolloutJob) -> dict | None:
    """One rollout written as a route; its summary with ``success``, or None if too short to keep."""
    done = Path(job.root) / "routes" / job.route_id / "episode.json"
    if done.exists():
        meta = json.loads(done.read_text())
        return meta["summary"] | {"success": meta["source"]["success"]}
    if not _TOOLS:
        from rivervln.language.text_encoder import TextEncoder
        from rivervln.sensors import Renderer

        _TOOLS.update(renderer=Renderer(), text=TextEncoder(), backbones={}, models={})
    if job.learner not in _TOOLS["models"]:
        backbone = checkpoint_backbone(job.learner, _TOOLS["backbones"])
        _TOOLS["models"][job.learner] = (*load_method(job.learner, backbone.name), backbone)
    model, policy, backbone = _TOOLS["models"][job.learner]
    scenario = Scenario(job.spec)
    seed = [job.round, job.spec.route.seed, job.spec.route.index, job.spec.trial]
    agent = MixtureAgent(PolicyAgent(model, policy, backbone, _TOOLS["text"]), ExpertAgent.for_scenario(scenario),
                         job.beta, np.random.default_rng(seed + [29]))
    result = rollout(scenario, agent, _TOOLS["renderer"])
    success = bool(episode_metrics(result.record)["success"])
    summary = write_rollout(Path(job.root), job.route_id, scenario, result,
                            int(np.random.default_rng(seed + [31]).integers(2**31 - 1)), _TOOLS["renderer"],
                            {"kind": "dagger", "round": job.round, "beta": job.beta, "learner": job.learner,
                             "episode": job.spec.to_dict(), "success": success})
    return None if summary is None else summary | {"success": success}


def run_rollouts(jobs: list[RolloutJob], workers: int):
    """Summaries (or None) in job order, ``workers`` processes (1: in this process)."""
    if workers <= 1:
        _init(int(os.environ.get("RIVERVLN_THREADS", "1")))
        yield from map(run_job, jobs)
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_init, initargs=(1,)) as pool:
        yield from pool.map(run_job, jobs, chunksize=1)
