"""Every JSON file rivervln reads goes through one bounded reader (issue 34): a FIFO or a device is refused
before it is opened, a file over the cap before it is read, each with its kind's named error, one line."""

import os
import shutil
import threading
from contextlib import contextmanager

import pytest
from click.testing import CliRunner

from rivervln.cli import main

MAX_JSON_BYTES = 64 << 20  # rivervln.utils.bounded_read.MAX_JSON_BYTES, the documented cap

ROUTE_FILE = "routes/{rid}/episode.json"


@contextmanager
def fifo(path):
    """A FIFO at ``path``; a writer that opens and closes it at once lets a reader that opened it see an
    empty file instead of blocking for ever (so the test fails rather than hangs on code that opens it)."""
    path.unlink(missing_ok=True)
    os.mkfifo(path)

    opened = threading.Event()

    def writer():
        os.close(os.open(path, os.O_WRONLY))
        opened.set()

    t = threading.Thread(target=writer, daemon=True)
    t.start()
    try:
        yield path
        assert not opened.is_set(), f"{path} was opened for reading"
    finally:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # releases the writer where nobody read
        t.join(5)
        os.close(fd)


def oversized(path):
    path.unlink(missing_ok=True)
    with open(path, "wb") as fh:  # sparse: no disk, no memory
        fh.truncate(MAX_JSON_BYTES + 1)
    return path


def _one_line_error(res, name):
    assert res.exit_code == 1, res.output
    assert len(res.output.rstrip("\n").splitlines()) == 1, res.output
    assert res.output.startswith(f"Error: {name}: "), res.output


@pytest.fixture()
def copy(tiny, tmp_path):
    root = tmp_path / "d"
    shutil.copytree(tiny, root)
    return root


def _rid(root):
    from rivervln.data import RiverVLNDataset

    return RiverVLNDataset(root).route_ids()[0]


CASES = {  # name -> (file to replace, CLI args, error)
    "world": (lambda d, t: t / "w.json", lambda d, t: ["world", "info", str(t / "w.json")], "WorldFormatError"),
    "instructions": (lambda d, t: t / "i.jsonl", lambda d, t: ["eval", "instructions", str(t / "i.jsonl")],
                     "InstructionSetError"),
    "manifest": (lambda d, t: d / "dataset.json", lambda d, t: ["dataset", "stats", str(d)], "DatasetFormatError"),
    "episode": (lambda d, t: d / ROUTE_FILE.format(rid=_rid(d)), lambda d, t: ["dataset", "stats", str(d)],
                "DatasetFormatError"),
    "record": (lambda d, t: t / "r.json", lambda d, t: ["export-mcap", str(t / "r.json"), "--out", str(t / "b")],
               "ExportError"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_an_oversized_json_file_is_refused_unread(copy, tmp_path, name):
    target, args, error = CASES[name]
    path = target(copy, tmp_path)
    cli = args(copy, tmp_path)
    oversized(path)
    res = CliRunner().invoke(main, cli)
    _one_line_error(res, error)
    assert "MiB" in res.output and "bytes" in res.output, res.output


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_fifo_json_file_is_refused_unopened(copy, tmp_path, name):
    target, args, error = CASES[name]
    path = target(copy, tmp_path)
    cli = args(copy, tmp_path)
    with fifo(path):
        res = CliRunner().invoke(main, cli)
    _one_line_error(res, error)
    assert "not a regular file" in res.output, res.output


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
def test_a_device_is_no_world_file(device):
    res = CliRunner().invoke(main, ["world", "info", device])
    _one_line_error(res, "WorldFormatError")
    assert "not a regular file" in res.output


def test_an_oversized_checkpoint_config_is_a_checkpoint_error(tmp_path):
    from rivervln.errors import CheckpointError
    from rivervln.policies.checkpoint import read_config

    oversized(tmp_path / "config.json")
    with pytest.raises(CheckpointError, match="MiB"):
        read_config(tmp_path)


def test_output_folders_files_are_read_bounded(tmp_path):
    from rivervln.errors import RiverVLNError
    from rivervln.evaluation.closed_loop_outputs import saved_record
    from rivervln.utils.owned_outputs import LEDGER, ForeignOutputError, OwnedOutputs, json_with_keys

    with fifo(tmp_path / "info.json") as p:
        assert json_with_keys(p, ["a"]) is False
    with fifo(tmp_path / LEDGER), pytest.raises(ForeignOutputError):
        OwnedOutputs(tmp_path, "demo")
    with fifo(tmp_path / "ep.json") as p, pytest.raises(RiverVLNError, match="not an episode record"):
        saved_record(p)


def test_the_reports_inputs_are_read_bounded(tmp_path):
    from rivervln.evaluation.report_inputs import ReportError, read_map, read_record, read_rows

    with fifo(tmp_path / "eval_info.json"), pytest.raises(ReportError, match="not a regular file"):
        read_rows(tmp_path)
    with pytest.raises(ReportError, match="MiB"):
        read_rows(oversized(tmp_path / "eval_info.json").parent)
    row = {"episode_id": "e", "method": "m", "group": "g", "success": False}
    for folder, name, read in (("episodes", "e.json", lambda: read_record(tmp_path, row)),
                               ("media", "e.png", lambda: read_map(tmp_path, "m", "e"))):
        (tmp_path / folder / "m").mkdir(parents=True)
        with fifo(tmp_path / folder / "m" / name), pytest.raises(ReportError, match="not a regular file"):
            read()


@pytest.mark.parametrize("data", [b"\x00\xff\xfe", b'{"id": 1}\n\xff\n'])
def test_an_instruction_set_of_bad_utf8_is_one_line(tmp_path, data):
    path = tmp_path / "b.jsonl"
    path.write_bytes(data)
    res = CliRunner().invoke(main, ["eval", "instructions", str(path)])
    _one_line_error(res, "InstructionSetError")
    assert "UTF-8" in res.output
def test_the_cap_is_the_readers():
    from rivervln.utils.bounded_read import MAX_JSON_BYTES as cap

    assert cap == MAX_JSON_BYTES
