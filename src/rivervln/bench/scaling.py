"""Throughput against workers: closed-loop episodes per second (``eval closed-loop``) and routes per
second (``dataset build``), on the local process pool and on Ray (a private instance on this machine),
at 1 and 2 workers. Each figure is the whole job as a user runs it, worker start-up included (spawning,
loading the models, making a renderer), so it is what ``--workers`` buys, not a kernel's speed-up."""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Iterator

from rivervln.data.builder import SMALL_SCALE
from rivervln.tasks.splits import VAL

EXECUTOR_ORDER = ("local", "ray")


def scaling(episodes: int = 8, routes: int = 16, workers: tuple[int, ...] = (1, 2)) -> Iterator[str]:
    """One line per (job, executor, workers): its rate, and its speed-up over one local worker."""
    try:
        import ray  # noqa: F401
        executors = EXECUTOR_ORDER
    except ImportError:
        executors = ("local",)
    jobs = {"eval_closed_loop": (_episodes_per_s, episodes, "episodes/s"),
            "dataset_build": (_routes_per_s, routes, "routes/s")}
    for job, (measure, count, unit) in jobs.items():
        base = None
        for executor in executors:
            for w in workers:
                rate = measure(count, w, executor)
                base = base or rate
                yield (f"scaling_{job}_{executor}_{w}: {rate:.3f} {unit} ({count} in {count / rate:.1f} s, "
                       f"{w} worker{'s' * (w > 1)}, {rate / base:.2f}x one local worker; {os.cpu_count()} cores)")
    if "ray" in executors:
        import ray

        ray.shutdown()


def _episodes_per_s(count: int, workers: int, executor: str) -> float:
    from rivervln.closed_loop import episode_specs
    from rivervln.evaluation.closed_loop_eval import evaluate_closed_loop
    from rivervln.evaluation.closed_loop_jobs import resolve_checkpoints

    half = count // 2
    groups = {"left": episode_specs(VAL, ["left"], count - half), "right": episode_specs(VAL, ["right"], half)}
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        evaluate_closed_loop(resolve_checkpoints(None, ["pgt-nav"]), groups, out, workers=workers,
                             executor=executor, videos=0, progress=False)
        return count / (time.perf_counter() - start)


def _routes_per_s(count: int, workers: int, executor: str) -> float:
    from rivervln.data import build_dataset

    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        build_dataset(out, SMALL_SCALE, seed=0, workers=workers, executor=executor, progress=False, limit=count)
        return count / (time.perf_counter() - start)
