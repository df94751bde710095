"""A failed run names its error and leaves no empty output folder; a bad checkpoint is a CheckpointError
at the command line."""
import shutil

import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.policies.factory import DEFAULT_CHECKPOINT as CHECKPOINT


@pytest.fixture()
def truncated(tmp_path):
    d = tmp_path / "ck"
    shutil.copytree(CHECKPOINT, d)
    (d / "model.safetensors").write_bytes((d / "model.safetensors").read_bytes()[:1000])
    return d


def test_a_failed_closed_loop_run_and_demo_leave_no_output_folder(truncated, tmp_path):
    out = tmp_path / "eval"
    res = CliRunner().invoke(main, ["eval", "closed-loop", "--checkpoint", str(truncated), "--methods", "pgt-nav",
                                    "--tasks", "left", "--trials", "1", "--workers", "1", "--out", str(out)])
    assert res.exit_code == 1 and "CheckpointError" in res.output and "truncated" in res.output, res.output
    assert not out.exists(), "no empty output folder"
    res = CliRunner().invoke(main, ["demo", "--checkpoint", str(truncated), "--out", str(tmp_path / "demo")])
    assert res.exit_code == 1 and "CheckpointError" in res.output
    assert not (tmp_path / "demo").exists()


def test_a_failed_train_leaves_no_output_folder_but_keeps_one_that_was_there(tiny, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(tiny, data, ignore=shutil.ignore_patterns("features"))  # no feature cache
    for out in (tmp_path / "new", tmp_path / "mine"):
        if out.name == "mine":
            out.mkdir()
        res = CliRunner().invoke(main, ["train", "--data", str(data), "--method", "pgt-nav", "--epochs", "1",
                                        "--out", str(out)])
        assert res.exit_code == 1 and "no cached features" in res.output, res.output
    assert not (tmp_path / "new").exists() and (tmp_path / "mine").is_dir()
