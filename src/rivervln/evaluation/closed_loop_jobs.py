"""The closed-loop evaluation's jobs: one episode of one method each, and the worker tools they share.

A worker process keeps one renderer, its backbones, the text encoder and the loaded policies
(:func:`worker_tools`) between jobs; every episode is a pure function of its spec, so results do not
depend on the number of workers. A job writes ``OUT/episodes/<method>/<episode_id>.json`` (reused
where its spec matches and its other inputs are what the spec makes: ``record_inputs``) and, for the
first ``videos`` episodes of a group, the map and camera GIF.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from rivervln.closed_loop import SCENARIO_AGENTS, ClosedLoopConfig, EpisodeSpec, PolicyAgent, Scenario, run_episode
from rivervln.errors import ConfigError
from rivervln.evaluation.closed_loop_metrics import episode_metrics
from rivervln.evaluation.closed_loop_outputs import episode_row, reused_row, saved_record
from rivervln.evaluation.variants import VARIANTS
from rivervln.policies import checkpoint as ck
from rivervln.policies.factory import SHIPPED_CHECKPOINTS, load_policy
from rivervln.policies.registry import METHODS
from rivervln.utils import parallel
from rivervln.utils.atomic import write_json_atomic


@dataclass(frozen=True)
class Job:
    method: str
    checkpoint: str | None  # None for a checkpoint-free agent
    group: str  # a task name or "test-unseen"
    spec: EpisodeSpec
    media: bool
    out: str
    config: ClosedLoopConfig
    runtime: str = "auto"  # load_policy's


def known_methods() -> list[str]:
    return [*SCENARIO_AGENTS, *METHODS, *VARIANTS]


def resolve_checkpoints(checkpoint: str | Path | None, methods: list[str]) -> dict[str, Path | None]:
    """Method -> checkpoint directory (None for the checkpoint-free agents): ``checkpoint`` is one
    checkpoint (config.json inside) for a single learned method, or a folder of ``<method>/``
    checkpoints (default: the shipped ``checkpoints/``)."""
    unknown = [m for m in methods if m not in known_methods()]
    if unknown:
        raise ConfigError(f"unknown method(s) {unknown}; choose from {known_methods()}")
    base = {m: VARIANTS[m].base if m in VARIANTS else m for m in methods}
    learned = [m for m in methods if base[m] in METHODS]
    root = Path(checkpoint) if checkpoint else SHIPPED_CHECKPOINTS
    out: dict[str, Path | None] = {m: None for m in methods}
    if not learned:
        return out
    if (root / "config.json").exists():
        if len({base[m] for m in learned}) != 1:
            raise ConfigError(f"{root} is one checkpoint; pass a folder of <method>/ checkpoints for {learned}")
        found = {m: root for m in learned}
    else:
        found = {m: root / base[m] for m in learned}
        missing = [m for m, p in found.items() if not (p / "config.json").exists()]
        if missing:
            raise ConfigError(f"no checkpoint for {missing} under {root}; train them (rivervln train --method M "
                              f"--out {root}/M) or pass --checkpoint")
    for m, path in found.items():
        ck.require_method(path, ck.read_config(path).get("method"), base[m])
    return out | found


def worker_tools(learned: bool = True) -> dict:
    """The worker's renderer and, once a learned method needs them, its backbone and text encoder."""
    from rivervln.sensors import Renderer

    tools = parallel.worker_local("closed-loop tools", lambda: {"renderer": Renderer(), "models": {}})
    if learned and "text" not in tools:
        from rivervln.language.text_encoder import TextEncoder

        tools.update(backbones={}, text=TextEncoder())
    return tools


def make_agent(method: str, scenario: Scenario, tools: dict, checkpoint: str | None, runtime: str = "auto"):
    """The agent of ``method`` for ``scenario``: a checkpoint-free agent, or the learned policy."""
    if method in SCENARIO_AGENTS:
        return SCENARIO_AGENTS[method](scenario)
    return learned_agent(checkpoint, tools, runtime,
                         **(VARIANTS[method].agent_options if method in VARIANTS else {}))


def learned_agent(checkpoint: str, tools: dict, runtime: str = "auto", **options) -> PolicyAgent:
    """A fresh ``PolicyAgent`` of ``checkpoint`` (``options``: PolicyAgent's keyword arguments); its model
    and backbone are loaded once per worker and runtime."""
    key = (checkpoint, runtime)
    if key not in tools["models"]:
        tools["models"][key] = load_policy(checkpoint, tools["backbones"], runtime)
    model, policy, backbone, processor = tools["models"][key]
    return PolicyAgent(model, policy, backbone, tools["text"], processor=processor, **options)


def run_job(job: Job, watch=None) -> dict:
    """One episode; writes its record (and media) and returns the metrics row."""
    path = Path(job.out) / "episodes" / job.method / f"{job.spec.episode_id}.json"
    if path.exists():
        saved = saved_record(path)
        if saved.get("spec") == json.loads(json.dumps(job.spec.to_dict())):  # as JSON keeps it (lists)
            return reused_row(path, saved, job.method, job.group, job.spec)  # its other inputs checked there
    tools = worker_tools(learned=job.checkpoint is not None)
    scenario = Scenario(job.spec)
    agent = make_agent(job.method, scenario, tools, job.checkpoint, job.runtime)
    plan, source = scenario.decomposed_plan()
    cfg = dataclasses.replace(job.config, record_images=True) if job.media else job.config
    result = run_episode(scenario, agent, tools["renderer"], cfg, plan, watch=watch, decompose=False)
    record = dataclasses.replace(result.episode, method=job.method, group=job.group, plan_source=source)
    record.metrics = episode_metrics(record)
    row = episode_row(job.spec.episode_id, job.method, job.group, record, record.metrics,
                      agent.backbone.runtime if isinstance(agent, PolicyAgent) else None,
                      agent.policy_runtime if isinstance(agent, PolicyAgent) else None)
    record.row = row
    if job.media:
        from rivervln.evaluation.episode_media import save_episode_gif, save_episode_map

        media = Path(job.out) / "media" / job.method
        save_episode_map(scenario.world, record, media / f"{job.spec.episode_id}.png")
        save_episode_gif(record, result.images, media / f"{job.spec.episode_id}.gif")
    write_json_atomic(path, record.to_dict())
    return row


def map_jobs(fn, jobs: list, workers: int, executor: str = "local", threads: int = 1, ray_address: str | None = None):
    """``fn(job)`` for every job on ``workers`` processes (:func:`rivervln.utils.parallel.map_jobs`); each worker
    runs torch on ``threads`` threads (one by default: the workers share the cores) and keeps its tools
    (``worker_tools``) between jobs. Settings come in as arguments; nothing here reads the environment."""
    return parallel.map_jobs(fn, jobs, workers, executor, init=parallel.set_torch_threads, init_args=(threads,),
                             ray_address=ray_address)
