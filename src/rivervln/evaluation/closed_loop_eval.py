"""``rivervln eval closed-loop``: many closed-loop episodes in parallel, per-episode records, the
paper's Tables II and III.

    OUT/episodes/<method>/<episode_id>.json   the record (trajectory, observations, decisions, outcome)
                                              and its metrics; an existing file is reused (resumable)
                                              where its spec and the method's inputs match
    OUT/episodes/<method>.inputs.json         what the method's episodes were computed from (checkpoint
                                              content, runtime, configuration, version: episode_inputs)
    OUT/media/<method>/<episode_id>.png|.gif  top-down map and camera GIF for the first ``videos``
                                              episodes of each group
    OUT/eval_info.json                        LeRobot's shape: per_episode and aggregated
    OUT/table2.md|csv, OUT/table3.md|csv      the tables, with the paper's numbers beside ours

Methods are the registry's learned policies (each from a checkpoint, run as a ``PolicyAgent``) and the
checkpoint-free agents of :data:`rivervln.closed_loop.SCENARIO_AGENTS` (``expert``, the ceiling;
``straight`` and ``always-left``, floors). Each worker process keeps one renderer, backbone, text
encoder and the loaded policies; every episode is a pure function of its spec, so results do not
depend on the number of workers.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.resources
import json
import time
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from rivervln.closed_loop import SCENARIO_AGENTS, ClosedLoopConfig, EpisodeSpec, PolicyAgent, Scenario, run_episode
from rivervln.errors import CheckpointError, ConfigError
from rivervln.evaluation.closed_loop_metrics import aggregate, episode_metrics
from rivervln.evaluation.closed_loop_outputs import (
    INFO_FILE,
    episode_row,
    own_outputs,
    reused_row,
    saved_record,
    table2_suffix,
)
from rivervln.evaluation.episode_inputs import claim_method_folder, method_inputs, release_unused
from rivervln.evaluation.variants import VARIANTS
from rivervln.policies.onnx_policy import OnnxPolicy
from rivervln.policies.registry import METHODS
from rivervln.utils import parallel
from rivervln.utils.atomic import write_json_atomic
from rivervln.utils.folder_lock import exclusive_folder
from rivervln.utils.owned_outputs import OwnedOutputs

# The checkpoints shipped with rivervln, one <method>/ folder each: package data (src/rivervln/checkpoints/ in
# the source tree), so an installed wheel finds them from any folder.
SHIPPED_CHECKPOINTS = Path(str(importlib.resources.files("rivervln") / "checkpoints"))


@dataclass(frozen=True)
class Job:
    method: str
    checkpoint: str | None  # None for a checkpoint-free agent
    group: str  # a task name or "test-unseen"
    spec: EpisodeSpec
    media: bool
    out: str
    config: ClosedLoopConfig
    runtime: str = "auto"  # load_learned's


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
        return out | {m: root for m in learned}
    found = {m: root / base[m] for m in learned}
    missing = [m for m, p in found.items() if not (p / "config.json").exists()]
    if missing:
        raise ConfigError(f"no checkpoint for {missing} under {root}; train them (rivervln train --method M "
                          f"--out {root}/M) or pass --checkpoint")
    return out | found


def worker_tools(learned: bool = True) -> dict:
    """The worker's renderer and, once a learned method needs them, its backbone and text encoder."""
    from rivervln.sensors import Renderer

    tools = parallel.worker_local("closed-loop tools", lambda: {"renderer": Renderer(), "models": {}})
    if learned and "text" not in tools:
        from rivervln.language.text_encoder import TextEncoder

        tools.update(backbones={}, text=TextEncoder())
    return tools


RUNTIMES = ("auto", "onnx", "torch")  # what runs the backbone and the decisions: ONNX Runtime where installed,
# ONNX Runtime or an error, eager PyTorch


def checkpoint_backbone(checkpoint: str | Path, backbones: dict, runtime: str = "auto"):
    """The frozen backbone a checkpoint was trained on (built once per name into ``backbones``, on
    ``runtime``: "torch" eager PyTorch, else ONNX Runtime where it is installed)."""
    from rivervln.perception.backbone import backbone_from_name
    from rivervln.perception.backbone_spec import BackboneUnavailable
    from rivervln.policies import checkpoint as ck

    name = ck.read_config(checkpoint).get("backbone")  # CheckpointError names a bad checkpoint
    if name not in backbones:
        try:
            backbones[name] = backbone_from_name(name, runtime="torch" if runtime == "torch" else "auto")
        except BackboneUnavailable as e:
            raise CheckpointError(f"{checkpoint} was trained on features this rivervln cannot compute ({e}); "
                                  f"retrain it on features of a known backbone") from None
    return backbones[name]


def load_method(checkpoint: str | Path, backbone_name: str):
    """(model, PolicyConfig) of a checkpoint trained on ``backbone_name`` features (:class:`CheckpointError`
    naming the problem otherwise)."""
    from rivervln.policies import checkpoint as ck

    loaded = ck.load(checkpoint, backbone=backbone_name)
    return loaded.model, loaded.policy


def make_agent(method: str, scenario: Scenario, tools: dict, checkpoint: str | None, runtime: str = "auto"):
    """The agent of ``method`` for ``scenario``: a checkpoint-free agent, or the learned policy."""
    if method in SCENARIO_AGENTS:
        return SCENARIO_AGENTS[method](scenario)
    return learned_agent(checkpoint, tools, runtime,
                         **(VARIANTS[method].agent_options if method in VARIANTS else {}))


def load_learned(checkpoint: str | Path, backbones: dict, runtime: str = "auto"):
    """(model, PolicyConfig, backbone) of a learned policy's checkpoint, its backbone built once per name
    into ``backbones``. ``runtime`` "auto": the backbone and the model's decisions on ONNX Runtime where
    it is installed and matches (:class:`~rivervln.policies.onnx_policy.OnnxPolicy`); "onnx": the
    same, and a :class:`ConfigError` where it cannot; "torch": eager PyTorch for both."""
    if runtime not in RUNTIMES:
        raise ConfigError(f"unknown runtime {runtime!r}; choose one of {list(RUNTIMES)}")
    backbone = checkpoint_backbone(checkpoint, backbones, runtime)
    model, policy = load_method(checkpoint, backbone.name)
    if runtime != "torch":
        model = OnnxPolicy.export(model, policy) or model
    if runtime == "onnx" and (backbone.runtime != "onnxruntime" or getattr(model, "runtime", "torch") != "onnxruntime"):
        raise ConfigError("--runtime onnx needs ONNX Runtime for the backbone and the policy (pip install "
                          "'rivervln[fast]'); or run with --runtime torch")
    return model, policy, backbone


def policy_runtime(agent) -> str | None:
    """What runs a learned agent's decisions ("onnxruntime" or "torch"); None for the others."""
    if not isinstance(agent, PolicyAgent):
        return None
    return getattr(agent.model, "runtime", "torch")  # an OnnxPolicy says so; an eager network has none


def learned_agent(checkpoint: str, tools: dict, runtime: str = "auto", **options) -> PolicyAgent:
    """A fresh ``PolicyAgent`` of ``checkpoint`` (``options``: PolicyAgent's keyword arguments); its model
    and backbone are loaded once per worker and runtime."""
    key = (checkpoint, runtime)
    if key not in tools["models"]:
        tools["models"][key] = load_learned(checkpoint, tools["backbones"].setdefault(runtime, {}), runtime)
    model, policy, backbone = tools["models"][key]
    return PolicyAgent(model, policy, backbone, tools["text"], **options)


def run_job(job: Job, watch=None) -> dict:
    """One episode; writes its record (and media) and returns the metrics row."""
    path = Path(job.out) / "episodes" / job.method / f"{job.spec.episode_id}.json"
    if path.exists():
        saved = saved_record(path)
        if saved.get("spec") == json.loads(json.dumps(job.spec.to_dict())):  # as JSON keeps it (lists)
            return reused_row(path, saved, job.method, job.group, job.spec.episode_id)
    tools = worker_tools(learned=job.checkpoint is not None)
    scenario = Scenario(job.spec)
    agent = make_agent(job.method, scenario, tools, job.checkpoint, job.runtime)
    plan, source = scenario.decomposed_plan()
    cfg = dataclasses.replace(job.config, record_images=True) if job.media else job.config
    result = run_episode(scenario, agent, tools["renderer"], cfg, plan, watch=watch, decompose=False)
    record = dataclasses.replace(result.episode, method=job.method, group=job.group, plan_source=source)
    record.metrics = episode_metrics(record)
    row = episode_row(job.spec.episode_id, job.method, job.group, record, record.metrics,
                      agent.backbone.runtime if isinstance(agent, PolicyAgent) else None, policy_runtime(agent))
    record.row = row
    if job.media:
        from rivervln.evaluation.episode_media import save_episode_gif, save_episode_map

        media = Path(job.out) / "media" / job.method
        save_episode_map(scenario.world, record, media / f"{job.spec.episode_id}.png")
        save_episode_gif(record, result.images, media / f"{job.spec.episode_id}.gif")
    write_json_atomic(path, record.to_dict())
    return row


def evaluate_closed_loop(checkpoints: dict[str, Path | None], groups: dict[str, list[EpisodeSpec]], out: str | Path,
                         workers: int = 1, executor: str = "local", videos: int = 0,
                         config: ClosedLoopConfig | None = None, progress: bool = True, watch=None,
                         ray_address: str | None = None, runtime: str = "auto") -> dict:
    """Every method on every group's episodes; ``watch`` (one worker only) is told of each episode;
    ``runtime`` what runs the learned agents' backbone and decisions (:func:`load_learned`)."""
    if runtime not in RUNTIMES:
        raise ConfigError(f"unknown runtime {runtime!r}; choose one of {list(RUNTIMES)}")
    if watch is not None and (workers > 1 or executor != "local"):
        raise ConfigError("a live view watches the episodes of one local worker: use --workers 1")
    if not checkpoints:
        raise ConfigError("no method to evaluate: name at least one (--methods, comma-separated, e.g. pgt-nav,expert)")
    if not any(groups.values()):
        raise ConfigError("no episode to run: name at least one task family (--tasks, comma-separated, or 'all')")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out} is a file; --out must be a folder")
    cfg = config or ClosedLoopConfig()
    with exclusive_folder(out, "eval closed-loop"):
        owned = own_outputs(out, checkpoints, groups, videos)
        try:
            made = [out / "episodes" / m for m, ck in checkpoints.items()
                    if claim_method_folder(out / "episodes" / m, method_inputs(m, ck, runtime, cfg.__dict__), owned)]
        except BaseException:
            owned.release_if_unused()
            raise
        try:
            return _evaluate(checkpoints, groups, out, workers, executor, videos, cfg, progress, watch,
                             ray_address, runtime, owned)
        except BaseException:
            for folder in made:
                release_unused(folder)
            owned.release_if_unused()
            raise


def _evaluate(checkpoints, groups, out: Path, workers, executor, videos, cfg: ClosedLoopConfig, progress, watch,
              ray_address, runtime, owned: OwnedOutputs) -> dict:
    jobs = [Job(m, None if ck is None else str(ck), g, spec, i < videos, str(out), cfg, runtime)
            for m, ck in checkpoints.items() for g, specs in groups.items() for i, spec in enumerate(specs)]
    start = time.perf_counter()
    job_fn = functools.partial(run_job, watch=watch) if watch is not None else run_job
    episodes = map_jobs(job_fn, jobs, workers, executor, ray_address=ray_address)
    rows = list(tqdm(episodes, total=len(jobs), unit="episode", disable=not progress, desc="closed loop"))
    results = {m: {g: aggregate([r for r in rows if r["method"] == m and r["group"] == g]) for g in groups}
               for m in checkpoints}
    for m in checkpoints:
        tasks = [g for g in groups if g != "test-unseen"]
        results[m]["average"] = _mean_of_rows([results[m][g] for g in tasks])
    info = {"per_episode": rows, "aggregated": results, "eval_s": time.perf_counter() - start,
            "eval_ep_s": (time.perf_counter() - start) / max(len(jobs), 1),
            "pc_success": {m: 100.0 * sum(r["success"] for r in rows if r["method"] == m)
                           / max(sum(r["method"] == m for r in rows), 1) for m in checkpoints},
            **{f"{part}_runtime": {m: ", ".join(sorted({r.get(f"{part}_runtime") for r in rows if r["method"] == m}
                                                       - {None})) or None for m in checkpoints}
               for part in ("backbone", "policy")},
            "config": cfg.__dict__, "checkpoints": {m: None if p is None else str(p) for m, p in checkpoints.items()}}
    owned.write_json(INFO_FILE, info)
    return info


def _mean_of_rows(aggs: list[dict]) -> dict:
    keys = ("sr", "scr", "plr", "coll", "wpr", "g_acc", "p_acc", "branch", "spl", "ndtw")
    out = {"trials": sum(a.get("trials", 0) for a in aggs)}
    for k in keys:
        vals = [a[k] for a in aggs if a.get(k) is not None]
        out[k] = sum(vals) / len(vals) if vals else None
    return out


def map_jobs(fn, jobs: list, workers: int, executor: str = "local", threads: int = 1, ray_address: str | None = None):
    """``fn(job)`` for every job on ``workers`` processes (:func:`rivervln.utils.parallel.map_jobs`); each worker
    runs torch on ``threads`` threads (one by default: the workers share the cores) and keeps its tools
    (``worker_tools``) between jobs. Settings come in as arguments; nothing here reads the environment."""
    return parallel.map_jobs(fn, jobs, workers, executor, init=parallel.set_torch_threads, init_args=(threads,),
                             ray_address=ray_address)


def write_tables(info: dict, out: str | Path) -> str:
    """Table II (PGT-NAV per task) and Table III (every method, pooled left/right) as Markdown and CSV
    under OUT; returns the Markdown of the tables there is data for."""
    from rivervln.evaluation.closed_loop_tables import (
        rows_csv,
        table2_markdown,
        table2_rows,
        table3_markdown,
        table3_rows,
        task_sr_markdown,
        task_sr_rows,
    )

    out = Path(out)
    text, files = [], {}
    agg = info["aggregated"]
    for method in ("pgt-nav", *(v for v in VARIANTS if VARIANTS[v].base == "pgt-nav")):
        if method in agg and any(g not in ("average", "test-unseen") for g in agg[method]):
            md, suffix = table2_markdown(agg[method]), table2_suffix(method)
            files |= {f"table2{suffix}.md": md + "\n", f"table2{suffix}.csv": rows_csv(table2_rows(agg[method]))}
            label = VARIANTS[method].label if method in VARIANTS else "PGT-NAV"
            text.append(f"Table II: closed-loop performance ({label})\n\n" + md)
    if len(agg) > 1 and any(g not in ("average", "test-unseen") for a in agg.values() for g in a):
        md = task_sr_markdown(agg)
        files |= {"task_sr.md": md + "\n", "task_sr.csv": rows_csv(task_sr_rows(agg))}
        text.append("SR per task, every method (floors and ceiling included)\n\n" + md)
    pooled = {m: aggregate([r for r in info["per_episode"] if r["method"] == m and r["group"] in ("left", "right")])
              for m in agg}
    pooled = {m: a for m, a in pooled.items() if a["trials"]}
    if len(pooled) > 1:
        md = table3_markdown(pooled)
        files |= {"table3.md": md + "\n", "table3.csv": rows_csv(table3_rows(pooled))}
        text.append("Table III: closed-loop comparison and ablation on left/right bridge-opening tasks\n\n" + md)
    with exclusive_folder(out, "eval closed-loop"):  # the ledger has one writer
        owned = OwnedOutputs(out, "eval closed-loop")
        owned.check(files)  # all, before any is written
        for name, content in files.items():
            owned.write_text(name, content)
    return "\n\n".join(text)
