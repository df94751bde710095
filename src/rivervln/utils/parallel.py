"""The one way rivervln runs many independent jobs: in this process, a local process pool, or Ray.

``map_jobs(fn, jobs, workers, executor, init, init_args)`` calls ``fn(job)`` for every job. Locally the
results come in job order; with Ray, as jobs finish. ``init(*init_args)`` runs once in each worker
process before its first job (with one worker: once, in this process), so a worker can set itself up
(torch's thread count, say); the state a worker keeps between jobs (a renderer, loaded models) is
:func:`worker_local`'s, made on first use in each process. Processes are spawned, never forked: an
OpenGL context or torch's thread pool does not survive a fork.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import TypeVar

from rivervln.errors import ConfigError

EXECUTORS = ("local", "ray")
T = TypeVar("T")
_LOCAL: dict[str, object] = {}  # this process's worker state, by key


def worker_local(key: str, make: Callable[[], T]) -> T:
    """This process's object for ``key``, made by ``make()`` the first time a job asks for it and kept
    for the process's later jobs (one renderer per worker, say)."""
    if key not in _LOCAL:
        _LOCAL[key] = make()
    return _LOCAL[key]  # type: ignore[return-value]


def map_jobs(fn: Callable, jobs: Sequence, workers: int = 1, executor: str = "local",
             init: Callable | None = None, init_args: tuple = ()) -> Iterator:
    """``fn(job)`` for each of ``jobs`` on ``workers`` processes of ``executor`` ("local" or "ray")."""
    if executor not in EXECUTORS:
        raise ConfigError(f"unknown executor {executor!r}; choose local or ray")
    if executor == "ray":
        return _ray(fn, jobs, workers, init, init_args)
    return _local(fn, jobs, workers, init, init_args)


def _local(fn, jobs, workers, init, init_args) -> Iterator:
    if workers <= 1:
        if init is not None:
            init(*init_args)
        yield from map(fn, jobs)
        return
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=init,
                             initargs=init_args) as pool:
        yield from pool.map(fn, jobs, chunksize=1)


def _ray(fn, jobs: Iterable, workers: int, init, init_args) -> Iterator:
    try:
        import ray
    except ImportError:
        raise ConfigError("--executor ray needs Ray: pip install 'rivervln[ray]'") from None
    ray.init(num_cpus=max(1, workers), ignore_reinit_error=True, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(num_cpus=1)(_ray_call)
    pending = [remote.remote(fn, init, init_args, job) for job in jobs]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        yield ray.get(done[0])


def _ray_call(fn, init, init_args, job):
    if init is not None:
        init(*init_args)  # a Ray worker may run several jobs; init is cheap and idempotent
    return fn(job)


def free_cores() -> int:
    """The cores not busy now: the ones this process may use, less the last minute's load (at least 1)."""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return max(1, usable - round(os.getloadavg()[0]))


def set_torch_threads(threads: int) -> None:
    """A worker's ``init``: torch (and the backbone's ONNX Runtime sessions) on ``threads`` threads."""
    import torch

    torch.set_num_threads(threads)
