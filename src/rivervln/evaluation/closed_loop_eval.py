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

The tables (``closed_loop_tables.write_tables``) are written beside them by the command.

Methods are the registry's learned policies (each from a checkpoint, run as a ``PolicyAgent``) and the
checkpoint-free agents of :data:`rivervln.closed_loop.SCENARIO_AGENTS` (``expert``, the ceiling;
``straight`` and ``always-left``, floors). Each worker process keeps one renderer, backbone, text
encoder and the loaded policies; every episode is a pure function of its spec, so results do not
depend on the number of workers.
"""

from __future__ import annotations

import functools
import time
from pathlib import Path

from tqdm import tqdm

from rivervln.closed_loop import ClosedLoopConfig, EpisodeSpec
from rivervln.errors import ConfigError
from rivervln.evaluation.closed_loop_jobs import Job, map_jobs, run_job
from rivervln.evaluation.closed_loop_metrics import run_aggregates
from rivervln.evaluation.closed_loop_outputs import INFO_FILE, own_outputs
from rivervln.evaluation.episode_inputs import claim_method_folder, method_inputs, release_unused
from rivervln.policies.factory import RUNTIMES
from rivervln.utils.folder_lock import exclusive_folder
from rivervln.utils.owned_outputs import OwnedOutputs


def evaluate_closed_loop(checkpoints: dict[str, Path | None], groups: dict[str, list[EpisodeSpec]], out: str | Path,
                         workers: int = 1, executor: str = "local", videos: int = 0,
                         config: ClosedLoopConfig | None = None, progress: bool = True, watch=None,
                         ray_address: str | None = None, runtime: str = "auto") -> dict:
    """Every method on every group's episodes; ``watch`` (one worker only) is told of each episode;
    ``runtime`` what runs the learned agents' backbone and decisions
    (:func:`~rivervln.policies.factory.load_policy`)."""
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
    info = {"per_episode": rows, **run_aggregates(rows, checkpoints, groups), "eval_s": time.perf_counter() - start,
            "eval_ep_s": (time.perf_counter() - start) / max(len(jobs), 1),
            **{f"{part}_runtime": {m: ", ".join(sorted({r.get(f"{part}_runtime") for r in rows if r["method"] == m}
                                                       - {None})) or None for m in checkpoints}
               for part in ("backbone", "policy")},
            "config": cfg.__dict__, "checkpoints": {m: None if p is None else str(p) for m, p in checkpoints.items()}}
    owned.write_json(INFO_FILE, info)
    return info

