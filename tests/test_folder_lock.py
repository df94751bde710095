"""One writer per output folder: a second writer is refused at once, a killed one leaves no stale lock."""
import os
import signal
import subprocess
import sys
import time

import pytest

from rivervln.data import build_dataset
from rivervln.utils.folder_lock import LOCK_NAME, FolderBusyError, exclusive_folder


def test_a_second_writer_is_refused_and_the_lock_goes_with_the_first(tmp_path):
    out = tmp_path / "out"
    with exclusive_folder(out, "dataset build"):
        assert (out / LOCK_NAME).is_file()
        with pytest.raises(FolderBusyError, match=r"`rivervln dataset build` \(process \d+\)"):
            with exclusive_folder(out, "eval closed-loop"):
                pass
    assert not (out / LOCK_NAME).exists(), "released: nothing of the lock is left"
    with exclusive_folder(out, "eval closed-loop"):
        pass


def test_a_build_into_a_folder_another_command_writes_is_refused_before_it_writes(tmp_path):
    out = tmp_path / "data"
    with exclusive_folder(out, "features"):
        with pytest.raises(FolderBusyError, match="features"):
            build_dataset(out, "tiny", seed=0, progress=False)
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME], "nothing written"


def test_a_killed_holder_leaves_no_stale_lock(tmp_path):
    out = tmp_path / "out"
    code = ("import sys, time; from rivervln.utils.folder_lock import exclusive_folder\n"
            f"with exclusive_folder({str(out)!r}, 'train'):\n    print('held', flush=True); time.sleep(60)\n")
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FolderBusyError, match=f"process {holder.pid}"):
            with exclusive_folder(out, "train"):
                pass
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    assert (out / LOCK_NAME).exists(), "SIGKILL gave it no chance to clean up"
    deadline = time.monotonic() + 5
    with exclusive_folder(out, "train"):  # the kernel dropped the dead process's lock
        assert time.monotonic() < deadline


def test_an_output_built_aside_appears_whole_or_not_at_all(tmp_path):
    from rivervln.utils.folder_lock import PARTIAL_MARK, build_then_rename

    out = tmp_path / "export"
    with build_then_rename(out, "dataset export") as work:
        assert work == tmp_path / "export.partial" and (work / PARTIAL_MARK).exists()
        (work / "data.txt").write_text("done")
    assert sorted(p.name for p in out.iterdir()) == ["data.txt"] and not work.exists()
    failed = tmp_path / "failed"
    with pytest.raises(RuntimeError, match="disk full"):
        with build_then_rename(failed, "import-bag") as work:
            (work / "half.txt").write_text("half")
            raise RuntimeError("disk full")
    assert not failed.exists() and not work.exists(), "nothing half-written is left"


def test_a_partial_folder_that_is_not_ours_is_never_deleted(tmp_path):
    from rivervln.utils.folder_lock import PARTIAL_MARK, build_then_rename

    out = tmp_path / "export"
    theirs = tmp_path / "export.partial"
    theirs.mkdir()
    (theirs / "notes.txt").write_text("mine")
    with pytest.raises(FolderBusyError, match="not made by rivervln"):
        with build_then_rename(out, "dataset export"):
            pass
    assert (theirs / "notes.txt").read_text() == "mine" and not out.exists()
    (theirs / "notes.txt").unlink()
    (theirs / PARTIAL_MARK).write_text("1 dataset export\n")  # an interrupted run of ours: cleared and rebuilt
    (theirs / "stale.bin").write_bytes(b"x")
    with build_then_rename(out, "dataset export") as work:
        assert sorted(p.name for p in work.iterdir() if p.name != LOCK_NAME) == [PARTIAL_MARK]
    with exclusive_folder(tmp_path / "other.partial", "import-bag"):
        (tmp_path / "other.partial" / PARTIAL_MARK).write_text("2 import-bag\n")
        with pytest.raises(FolderBusyError, match="import-bag"):
            with build_then_rename(tmp_path / "other", "import-bag"):
                pass
        assert (tmp_path / "other.partial" / PARTIAL_MARK).exists(), "the running writer's folder is untouched"


def test_a_demo_into_a_folder_another_demo_writes_is_refused_before_it_runs(tmp_path):
    from click.testing import CliRunner

    from rivervln.cli import main

    out = tmp_path / "demo"
    (out).mkdir()
    (out / "map.png").write_bytes(b"the first demo's")
    with exclusive_folder(out, "demo"):
        started = time.perf_counter()
        res = CliRunner().invoke(main, ["demo", "--out", str(out)])
        assert time.perf_counter() - started < 30, "refused at once, not after an episode"
    assert res.exit_code == 1 and "FolderBusyError" in res.output and "`rivervln demo`" in res.output, res.output
    assert (out / "map.png").read_bytes() == b"the first demo's", "the first demo's files untouched"


def test_dagger_and_instruction_swap_hold_their_folder(tiny, tmp_path):
    from rivervln.evaluation.dagger import DaggerConfig, run_dagger
    from rivervln.evaluation.instruction_swap import evaluate_instruction_swap
    from rivervln.policies.training import TrainConfig

    out = tmp_path / "out"
    with exclusive_folder(out, "dagger"):
        with pytest.raises(FolderBusyError, match="`rivervln dagger`"):
            run_dagger(tiny, out, "pgt-nav", DaggerConfig(rounds=1, workers=1), TrainConfig.named("cpu"), None,
                       progress=False)
        with pytest.raises(FolderBusyError, match="`rivervln dagger`"):
            evaluate_instruction_swap("no-checkpoint", [], out, progress=False)
    assert sorted(p.name for p in out.iterdir()) == [], "neither wrote anything"


def _outside_partial(tmp_path, out):
    """An outside folder that looks like a partial build of ours, and ``out.partial`` a link to it."""
    from rivervln.utils.folder_lock import PARTIAL_MARK

    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / PARTIAL_MARK).write_text("1 dataset export\n")
    (outside / "a.txt").write_text("keep me")
    out.with_name(out.name + ".partial").symlink_to(outside, target_is_directory=True)
    return outside


def test_a_linked_partial_folder_or_output_is_refused_never_followed(tmp_path):
    from rivervln.errors import ConfigError
    from rivervln.utils.folder_lock import PARTIAL_MARK, build_then_rename

    out = tmp_path / "export"
    outside = _outside_partial(tmp_path, out)
    with pytest.raises(ConfigError, match="link"):
        with build_then_rename(out, "dataset export"):
            pytest.fail("the body must not run")
    assert sorted(p.name for p in outside.iterdir()) == [PARTIAL_MARK, "a.txt"], "nothing deleted through the link"
    assert (outside / "a.txt").read_text() == "keep me" and not out.exists() and not out.is_symlink()
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    with pytest.raises(ConfigError, match="link"):
        with build_then_rename(dangling, "import-bag"):
            pytest.fail("the body must not run")
    assert not (tmp_path / "elsewhere").exists() and not (tmp_path / "dangling.partial").exists()


def test_dataset_export_refuses_a_linked_partial_folder(tiny, tmp_path):
    from click.testing import CliRunner

    from rivervln.cli import main

    out = tmp_path / "E"
    outside = _outside_partial(tmp_path, out)
    res = CliRunner().invoke(main, ["dataset", "export", str(tiny), "--format", "lerobot", "--out", str(out)])
    assert res.exit_code == 1 and "Error: ConfigError:" in res.output and "link" in res.output, res.output
    assert (outside / "a.txt").read_text() == "keep me" and not out.exists()


@pytest.mark.parametrize("kind", ["fifo", "link", "folder"])
def test_a_lock_path_that_is_no_regular_file_is_refused_by_name(tmp_path, kind):
    """A FIFO where the lock goes was truncated (an OSError traceback); a link was followed."""
    from rivervln.errors import ConfigError

    lock = tmp_path / LOCK_NAME
    {"fifo": lambda: os.mkfifo(lock), "link": lambda: lock.symlink_to(tmp_path / "elsewhere"),
     "folder": lambda: lock.mkdir()}[kind]()
    what = {"fifo": "a FIFO", "link": "a link", "folder": "a folder"}[kind]
    with pytest.raises(ConfigError, match=f"{LOCK_NAME} is {what}, not the lock file rivervln keeps"):
        with exclusive_folder(tmp_path, "dataset build"):
            pass
    assert not (tmp_path / "elsewhere").exists(), "nothing made through the link"
