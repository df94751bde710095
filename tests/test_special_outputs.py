"""An output path that is a FIFO, a device or a socket is no file to replace: every single-file output is
refused there with one `Error: OutputError:` line and the path is left as it was (`world sample --out
/dev/full` replaced the device with a JSON file)."""
import os
import socket
import stat

import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.errors import OutputError
from rivervln.utils.atomic import atomic_write_all, write_json_atomic


def _special(tmp_path, kind: str):
    path = tmp_path / f"out_{kind}"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "socket":
        sock = socket.socket(socket.AF_UNIX)
        sock.bind(str(path))
        sock.close()
    else:
        try:
            os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, 3))  # /dev/null's numbers
        except PermissionError:
            pytest.skip("this machine does not let the tests make a device node")
    return path


@pytest.mark.parametrize("kind", ["fifo", "socket", "device"])
def test_the_atomic_writers_refuse_a_path_that_is_no_file(tmp_path, kind):
    path = _special(tmp_path, kind)
    mode = os.lstat(path).st_mode
    with pytest.raises(OutputError, match="not a file rivervln may replace"):
        write_json_atomic(path, {"a": 1})
    other = tmp_path / "other.json"
    with pytest.raises(OutputError):
        atomic_write_all([(other, lambda t: t.write_text("x")), (path, lambda t: t.write_text("y"))])
    assert os.lstat(path).st_mode == mode and not other.exists(), "nothing replaced, nothing half-written"
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name], "no temporary file left"


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_world_sample_and_render_refuse_an_output_that_is_no_file(tmp_path, kind):
    path = _special(tmp_path, kind)
    mode = os.lstat(path).st_mode
    res = CliRunner().invoke(main, ["world", "sample", "--seed", "5", "--out", str(path)])
    assert res.exit_code == 1 and res.output.strip().splitlines()[-1].startswith("Error: OutputError: "), res.output
    world = tmp_path / "w.json"
    assert CliRunner().invoke(main, ["world", "sample", "--seed", "5", "--out", str(world)]).exit_code == 0
    res = CliRunner().invoke(main, ["render", str(world), "--size", "64x36", "--out", str(tmp_path / "f.png"),
                                    "--json", str(path)])
    assert res.exit_code == 1 and "Error: OutputError: " in res.output, res.output
    assert os.lstat(path).st_mode == mode and not (tmp_path / "f.png").exists()
