"""The one way rivervln runs many independent jobs: in this process, a local process pool, or Ray.

``map_jobs(fn, jobs, workers, executor, init, init_args, ray_address)`` calls ``fn(job)`` for every job.
Locally the results come in job order; with Ray, as jobs finish. Ray runs on this machine (a private
instance of ``workers`` CPUs) or, given ``ray_address``, on an existing cluster of any number of nodes
(``ray start --head`` on one, ``ray start --address HEAD:PORT`` on the others; docs/scaling.md): each
job then runs on whichever node has a free CPU, so every node needs the same rivervln installed and
the same view of the files a job reads and writes (a shared filesystem). ``init(*init_args)`` runs
once in each worker process before its first job (with one worker: once, in this process), so a
worker can set itself up (torch's thread count, say); the state a worker keeps between jobs (a
renderer, loaded models) is :func:`worker_local`'s, made on first use in each process. Processes
are spawned, never forked: an OpenGL context or torch's thread pool does not survive a fork.
Local workers never outlive the command: when it ends by an error, Ctrl-C or SIGTERM
(:func:`terminate_on_sigterm`) they are terminated at once instead of finishing their jobs into the
output, and on Linux each asks the kernel for SIGTERM should its parent die without a word (SIGKILL).
"""

from __future__ import annotations

import ctypes
import os
import signal
import socket
from collections.abc import Callable, Iterator, Sequence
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
             init: Callable | None = None, init_args: tuple = (), ray_address: str | None = None) -> Iterator:
    """``fn(job)`` for each of ``jobs`` on ``workers`` processes of ``executor`` ("local" or "ray"; locally
    never more processes than jobs or usable cores).
    ``ray_address`` (``HOST:PORT`` of a running cluster's head, or "auto") means Ray on that cluster;
    there ``workers`` caps the jobs in flight, and 1 means one per CPU of the cluster."""
    if executor not in EXECUTORS:
        raise ConfigError(f"unknown executor {executor!r}; choose local or ray")
    if ray_address is not None and executor != "ray":
        raise ConfigError("a Ray cluster address needs the ray executor (--executor ray)")
    if executor == "ray":
        return _ray(fn, jobs, workers, init, init_args, ray_address)
    return _local(fn, jobs, workers, init, init_args)


def _local(fn, jobs, workers, init, init_args) -> Iterator:
    workers = min(workers, len(jobs), usable_cores())  # never more processes than jobs or cores
    if workers <= 1:
        if init is not None:
            init(*init_args)
        yield from map(fn, jobs)
        return
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_worker_start,
                               initargs=(init, init_args))
    try:
        yield from pool.map(fn, jobs, chunksize=1)
    except BaseException:
        for proc in list(getattr(pool, "_processes", {}).values()):  # stop them now, mid-job
            proc.terminate()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


class Terminated(KeyboardInterrupt):
    """The process was sent SIGTERM (raised in its main thread, so every ``with`` and ``finally`` runs)."""


def terminate_on_sigterm():
    """From now on SIGTERM raises :class:`Terminated` in the main thread (the CLI installs it while a
    command runs); returns the handler it replaced."""
    def raise_terminated(signum, frame):
        raise Terminated()

    return signal.signal(signal.SIGTERM, raise_terminated)


def _worker_start(init: Callable | None, init_args: tuple) -> None:
    """A local worker's first act: die with its parent (Linux), ignore Ctrl-C (the parent handles it and
    terminates it), then the caller's ``init``."""
    try:
        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if init is not None:
        init(*init_args)


def _ray(fn, jobs: Sequence, workers: int, init, init_args, address: str | None) -> Iterator:
    ray = _connect_ray(workers, address)
    in_flight = workers if address is None or workers > 1 else max(1, int(ray.cluster_resources().get("CPU", 1)))
    remote = ray.remote(num_cpus=1)(_ray_call)
    waiting, pending = list(jobs)[::-1], []
    while waiting or pending:
        while waiting and len(pending) < in_flight:
            pending.append(remote.remote(fn, init, init_args, waiting.pop()))
        done, pending = ray.wait(pending, num_returns=1)
        yield ray.get(done[0])


def _connect_ray(workers: int, address: str | None):
    try:
        import ray
    except ImportError:
        raise ConfigError("--executor ray needs Ray: pip install 'rivervln[ray]'") from None
    quiet = {"ignore_reinit_error": True, "include_dashboard": False, "log_to_driver": False}
    joined = address if address is not None else f"this machine, {max(1, workers)} CPUs"
    if ray.is_initialized() and _LOCAL.get("ray joined") != joined:
        ray.shutdown()  # joined elsewhere (another cluster, or a private instance of another size)
    _LOCAL["ray joined"] = joined
    if address is None:
        ray.init(num_cpus=max(1, workers), **quiet)
        return ray
    _check_reachable(address)
    try:
        ray.init(address=address, **quiet)
    except (ConnectionError, ray.exceptions.RaySystemError) as exc:  # Ray's AuthenticationError is a ConnectionError
        raise ConfigError(f"could not join the Ray cluster at {address} ({type(exc).__name__}: {exc}); start one "
                          "with `ray start --head` and pass the address it prints, and give this machine the "
                          "cluster's auth token if it has one (RAY_AUTH_TOKEN)") from None
    return ray


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast, with the fix, where nothing listens at ``HOST:PORT`` (Ray itself retries for minutes)."""
    host, sep, port = address.rpartition(":")
    if address == "auto" or not sep or not port.isdigit():
        return  # "auto", or a form Ray resolves itself
    try:
        socket.create_connection((host.removeprefix("ray://") or "127.0.0.1", int(port)), timeout_s).close()
    except OSError as exc:
        raise ConfigError(f"no Ray cluster answers at {address} ({exc}); start one with `ray start --head "
                          f"--port {port}` and join other nodes with `ray start --address {address}`") from None


def _ray_call(fn, init, init_args, job):
    if init is not None:
        init(*init_args)  # a Ray worker may run several jobs; init is cheap and idempotent
    return fn(job)


def usable_cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def free_cores() -> int:
    """The cores not busy now: the ones this process may use, less the last minute's load (at least 1)."""
    return max(1, usable_cores() - round(os.getloadavg()[0]))


def set_torch_threads(threads: int) -> None:
    """A worker's ``init``: torch (and the backbone's ONNX Runtime sessions) on ``threads`` threads, at most
    the usable cores (more threads than cores only contend: 1,024 of them on 2 cores make no progress)."""
    import torch

    torch.set_num_threads(max(1, min(int(threads), usable_cores())))
