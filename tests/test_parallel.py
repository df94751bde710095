import math
import os

import pytest

from rivervln.errors import ConfigError
from rivervln.utils.parallel import map_jobs, worker_local


def test_local_jobs_come_back_in_order_with_one_init_per_process():
    calls = []
    assert list(map_jobs(abs, [-3, 2, -1], workers=1, init=calls.append, init_args=("ready",))) == [3, 2, 1]
    assert calls == ["ready"], "one worker: init runs once, in this process, before the first job"
    assert list(map_jobs(abs, list(range(-6, 0)), workers=2, init=math.factorial, init_args=(3,))) == \
        [6, 5, 4, 3, 2, 1], "a spawned pool keeps the jobs' order"


def test_an_unknown_executor_is_refused_before_any_job_runs():
    ran = []
    with pytest.raises(ConfigError, match="unknown executor 'slurm'"):
        map_jobs(ran.append, [1, 2], executor="slurm")
    assert not ran


def _state_of_this_worker(job: int) -> tuple[int, int, int]:
    made = worker_local("test state", list)
    made.append(job)
    return os.getpid(), id(made), len(made)


def test_worker_state_is_made_once_per_process_and_kept_between_its_jobs():
    for workers in (1, 2):
        rows = list(map_jobs(_state_of_this_worker, list(range(6)), workers=workers))
        per_process = {}
        for pid, ident, _ in rows:
            per_process.setdefault(pid, set()).add(ident)
        assert all(len(ids) == 1 for ids in per_process.values()), "one object per process"
        assert max(n for *_, n in rows) > 1, "a process's later jobs see its earlier jobs' state"


def _pid(_job) -> int:
    return os.getpid()


def test_workers_never_outnumber_the_jobs_or_the_cores(monkeypatch):
    import rivervln.utils.parallel as parallel

    assert {os.getpid()} == set(map_jobs(_pid, [1], workers=10 ** 6)), "one job: run here, no pool of a million"
    monkeypatch.setattr(parallel, "usable_cores", lambda: 1)
    assert set(map_jobs(_pid, list(range(5)), workers=64)) == {os.getpid()}, "one core: no pool at all"
    monkeypatch.setattr(parallel, "usable_cores", lambda: 2)
    pids = set(map_jobs(_pid, list(range(8)), workers=64))
    assert 1 <= len(pids) <= 2 and os.getpid() not in pids


def _children(pid: int) -> set[int]:
    """The live processes whose parent is ``pid`` (Linux /proc)."""
    out = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                out.add(int(entry))
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="reads /proc")
def test_sigterm_stops_the_command_and_its_workers_at_once(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "data"
    command = [sys.executable, "-m", "rivervln.cli", "dataset", "build", "--scale", "tiny", "--workers", "2",
               "--out", str(out)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    workers: set[int] = set()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:  # until both workers are at work
        workers |= {c for c in _children(proc.pid) if "spawn_main" in open(f"/proc/{c}/cmdline").read()}
        if len(workers) >= 2 and any((out / ".partial").glob("*/images/*.jpg")):
            break
        time.sleep(0.2)
    assert proc.poll() is None and len(workers) >= 2, "the build had started its two workers"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143 and "Terminated." in err and "Traceback" not in err, err
    time.sleep(1.0)
    assert not [w for w in workers if _alive(w)], "no worker outlives the command"
    before = sorted(p for p in out.rglob("*"))
    time.sleep(2.0)
    assert sorted(p for p in out.rglob("*")) == before, "nothing writes into --out any more"


def test_torch_threads_never_outnumber_the_cores():
    import torch

    from rivervln.utils.parallel import set_torch_threads, usable_cores

    before = torch.get_num_threads()
    try:
        set_torch_threads(1024)
        assert torch.get_num_threads() <= usable_cores()
    finally:
        torch.set_num_threads(before)
