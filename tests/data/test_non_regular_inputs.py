"""A file rivervln reads from its input is checked to be a regular file before it is opened, and refused by
name, saying what it is: a FIFO blocked import-bag (in sqlite's open, deaf to SIGTERM and Ctrl-C), a build,
`dataset verify` and the feature readers for ever; a device or a FIFO was reported as "missing". Each
command here runs in a child process under a timeout, so a regression fails instead of hanging."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
CLI_CHILD = """
import json, sys
from click.testing import CliRunner
from rivervln.cli import main
results = []
for args in json.loads(sys.argv[1]):
    res = CliRunner().invoke(main, args)
    results.append([res.exit_code, res.output, type(res.exception).__name__])
print(json.dumps(results))
"""


def _child(code: str, *args: str, timeout: float = 300) -> list:
    """The JSON a child Python running ``code`` prints last; killed (and the test failed) past ``timeout``."""
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=timeout,
                          cwd=TESTS, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                              [str(TESTS), *filter(None, [os.environ.get("PYTHONPATH")])])})
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _commands(commands: list[list[str]]) -> list:
    return _child(CLI_CHILD, json.dumps(commands))


def _one_line_error(result, name: str, *says: str) -> None:
    code, output, exception = result
    assert code == 1 and exception == "SystemExit", result
    line = output.strip().splitlines()[-1]  # after a progress bar's carriage returns, if any
    assert line.startswith(f"Error: {name}: ") and "Traceback" not in output, result
    for text in says:
        assert text in line, (text, result)


@pytest.fixture()
def copy(tiny, tmp_path):
    root = tmp_path / "d"
    shutil.copytree(tiny, root, ignore=shutil.ignore_patterns("features"))
    return root


def test_import_bag_refuses_a_fifo_or_a_device_before_the_reader_opens_it(tmp_path):
    for name in ("run.db3", "run.mcap", "run.bag"):
        os.mkfifo(tmp_path / name)
    (tmp_path / "fifo_metadata").mkdir()
    os.mkfifo(tmp_path / "fifo_metadata" / "metadata.yaml")
    folder = tmp_path / "fifo_storage"  # a rosbag2 folder whose metadata is whole, its storage a FIFO
    folder.mkdir()
    (folder / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n"
        "  relative_file_paths: [fifo_storage_0.db3]\n  duration: {nanoseconds: 1}\n"
        "  starting_time: {nanoseconds_since_epoch: 0}\n  message_count: 0\n  topics_with_message_count: []\n")
    os.mkfifo(folder / "fifo_storage_0.db3")
    bags = {"run.db3": "a FIFO", "run.mcap": "a FIFO", "run.bag": "a FIFO",
            "fifo_metadata/metadata.yaml": "a FIFO", "fifo_storage/fifo_storage_0.db3": "a FIFO"}
    paths = [(tmp_path / name, tmp_path / name.split("/")[0], kind) for name, kind in bags.items()]
    paths.append((Path(os.devnull), Path(os.devnull), "a character device"))
    results = _commands([["import-bag", str(bag), "--image-topic", "/camera", "--odom-topic", "/odom",
                          "--instruction", "Pass under the bridge, then stop.", "--out", str(tmp_path / f"out{i}")]
                         for i, (_, bag, _) in enumerate(paths)])
    for (named, _, kind), result in zip(paths, results, strict=True):
        _one_line_error(result, "BagImportError", f"{named} is {kind}, not a regular file")
    assert not any(p.name.startswith("out") for p in tmp_path.iterdir()), "nothing written"


def test_a_build_and_verify_name_a_fifo_in_a_dataset_instead_of_blocking_on_it(tiny, copy, tmp_path):
    frames = copy / "routes" / "val_0000" / "frames.parquet"
    frames.unlink()
    os.mkfifo(frames)  # verify read the frame table for its frame count: blocked for ever
    episode = tmp_path / "e" / "routes" / "train_0000" / "episode.json"
    episode.parent.mkdir(parents=True)
    os.mkfifo(episode)  # a resumed build said "missing"
    world = json.loads((tiny / "routes" / "train_0000" / "episode.json").read_text())["world"]
    (tmp_path / "w" / world).parent.mkdir(parents=True)
    os.mkfifo(tmp_path / "w" / world)  # the build read it to compare it with the world it makes: blocked
    verify, resume, build = _commands([["dataset", "verify", str(copy)],
                                       ["dataset", "build", "--out", str(tmp_path / "e"), "--scale", "tiny"],
                                       ["dataset", "build", "--out", str(tmp_path / "w"), "--scale", "tiny"]])
    _one_line_error(verify, "DatasetIntegrityError", f"{frames}: is a FIFO, not a regular file")
    _one_line_error(resume, "DatasetIntegrityError", f"{episode}: is a FIFO, not a regular file")
    _one_line_error(build, "DatasetIntegrityError", f"{tmp_path / 'w' / world} is a FIFO, not a regular file")
    assert not (tmp_path / "w" / "routes").exists(), "no route built on it"


def test_verify_names_every_entry_of_a_route_folder_that_is_no_recorded_regular_file(copy):
    route = copy / "routes" / "val_0000"
    os.mkfifo(route / "images" / "extra.jpg")  # ignored before
    (route / "empty").mkdir()  # ignored before
    (route / "images" / "nested" / "deeper").mkdir(parents=True)
    (route / "link.jpg").symlink_to(route / "images" / "00000.jpg")
    recorded = route / "images" / "00001.jpg"
    recorded.unlink()
    recorded.symlink_to(route / "images" / "00002.jpg")  # read through the link for its checksum before
    [result] = _commands([["dataset", "verify", str(copy)]])
    assert result[0] == 1 and "Traceback" not in result[1], result
    for says in (f"{route / 'images' / 'extra.jpg'}: is a FIFO, not a regular file, and not written by the build",
                 f"{route / 'empty'}: a folder holding no file the build recorded",
                 f"{route / 'images' / 'nested'}: a folder holding no file the build recorded",
                 f"{route / 'images' / 'nested' / 'deeper'}: a folder holding no file the build recorded",
                 f"{route / 'link.jpg'}: is a link, not a regular file, and not written by the build",
                 f"{recorded}: is a link, not a regular file (the build wrote one there)"):
        assert says in result[1], (says, result[1])
    assert f"{route / 'images'}: a folder" not in result[1], "the images' own folder is the build's"
