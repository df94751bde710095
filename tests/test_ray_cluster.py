"""The Ray executor on an existing multi-node cluster: the test starts a Ray cluster of two nodes on
this machine (``ray start --head`` and ``ray start --address``, one CPU each), points the executor at
it with an address, and checks that jobs ran on both nodes and that a dataset built through the CLI
on the cluster is byte-identical to the local build."""

import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from rivervln.errors import ConfigError  # noqa: E402
from rivervln.utils.parallel import map_jobs  # noqa: E402


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_cli() -> str:
    return str(Path(sys.executable).with_name("ray"))


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``HOST:PORT`` of a two-node Ray cluster started for this module, stopped after it."""
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(16), "RAY_USAGE_STATS_ENABLED": "0"}
    port = _free_port()
    address = f"127.0.0.1:{port}"
    temp = Path("/tmp") / f"rvr{secrets.token_hex(3)}"  # Ray's socket paths must stay short
    logs = tmp_path_factory.mktemp("ray")
    head = [_ray_cli(), "start", "--head", "--block", "--num-cpus", "1", "--port", str(port),
            "--node-ip-address", "127.0.0.1", "--include-dashboard", "false", "--temp-dir", str(temp),
            "--disable-usage-stats"]
    node = [_ray_cli(), "start", "--block", "--num-cpus", "1", "--address", address, "--node-ip-address", "127.0.0.1"]
    procs = [subprocess.Popen(head, env=env, stdout=open(logs / "head.log", "w"), stderr=subprocess.STDOUT)]
    saved = os.environ.get("RAY_AUTH_TOKEN")
    os.environ["RAY_AUTH_TOKEN"] = env["RAY_AUTH_TOKEN"]  # this process is the cluster's driver
    try:
        _wait(lambda: _listening(port), 60, "the head node", logs / "head.log")
        procs.append(subprocess.Popen(node, env=env, stdout=open(logs / "node.log", "w"), stderr=subprocess.STDOUT))
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
        _wait(lambda: sum(n["Alive"] for n in ray.nodes()) == 2, 60, "the second node", logs / "node.log")
        ray.shutdown()
        yield address
    finally:
        ray.shutdown()
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
        shutil.rmtree(temp, ignore_errors=True)
        if saved is None:
            os.environ.pop("RAY_AUTH_TOKEN", None)
        else:
            os.environ["RAY_AUTH_TOKEN"] = saved


def _listening(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), 1).close()
        return True
    except OSError:
        return False


def _wait(ready, seconds: float, what: str, log: Path) -> None:
    end = time.monotonic() + seconds
    while not ready():
        if time.monotonic() > end:
            pytest.fail(f"{what} of the test's Ray cluster did not come up in {seconds} s:\n{log.read_text()[-2000:]}")
        time.sleep(0.5)


def _where(job: int) -> tuple[int, str]:  # sent by value: the cluster's workers cannot import a test module
    time.sleep(0.5)  # long enough that one node alone could not take every job first
    return job, ray.get_runtime_context().get_node_id()


def test_jobs_run_on_both_nodes_of_an_existing_cluster(cluster):
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    rows = list(map_jobs(_where, list(range(8)), workers=1, executor="ray", ray_address=cluster))
    assert sorted(job for job, _ in rows) == list(range(8)), "every job ran once"
    assert len({node for _, node in rows}) == 2, "workers=1 on a cluster means one job per CPU of every node"


def test_a_dataset_built_on_the_cluster_equals_the_local_build(cluster, tiny, tmp_path):
    from click.testing import CliRunner

    from rivervln.cli import main

    out = tmp_path / "on-cluster"
    result = CliRunner().invoke(main, ["dataset", "build", "--out", str(out), "--scale", "tiny",
                                       "--ray-address", cluster])
    assert result.exit_code == 0, result.output
    built, local = (json.loads((p / "dataset.json").read_text()) for p in (out, tiny))
    assert built["episode_sha256"] == local["episode_sha256"]


def test_an_address_where_no_cluster_listens_is_a_named_error_at_once():
    port = _free_port()
    start = time.monotonic()
    with pytest.raises(ConfigError, match=f"no Ray cluster answers at 127.0.0.1:{port}.*ray start --head"):
        list(map_jobs(abs, [1], executor="ray", ray_address=f"127.0.0.1:{port}"))
    assert time.monotonic() - start < 10
    with pytest.raises(ConfigError, match="needs the ray executor"):
        map_jobs(abs, [1], executor="local", ray_address="127.0.0.1:1")


def test_eval_closed_loop_takes_the_address_and_names_a_missing_cluster(tmp_path):
    from click.testing import CliRunner

    from rivervln.cli import main

    out, port = tmp_path / "eval", _free_port()
    result = CliRunner().invoke(main, ["eval", "closed-loop", "--methods", "straight", "--tasks", "left",
                                       "--trials", "1", "--ray-address", f"127.0.0.1:{port}", "--out", str(out)])
    assert result.exit_code == 1 and f"no Ray cluster answers at 127.0.0.1:{port}" in result.output
    assert not out.exists(), "the failed command leaves no empty folder"
