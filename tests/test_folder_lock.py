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
