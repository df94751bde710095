import json
import math
import subprocess
import sys

import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from rivervln.cli import main


def test_world_sample_show_info(tmp_path):
    runner = CliRunner()
    out = tmp_path / "w.json"
    res = runner.invoke(main, ["world", "sample", "--seed", "3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "branches" in res.output and out.exists()
    data = json.loads(out.read_text())
    assert data["schema"] == "rivervln.world" and data["seed"] == 3
    png = tmp_path / "w.png"
    res = runner.invoke(main, ["world", "show", str(out), "--out", str(png)])
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    res = runner.invoke(main, ["world", "info", str(out)])
    assert res.exit_code == 0
    lines = [json.loads(line) for line in res.output.splitlines()]
    assert lines[0]["branch"] == 0 and any(line.get("category") == "bridge" for line in lines)


def test_ctrl_c_exits_130(tmp_path, monkeypatch):
    import rivervln.world

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(rivervln.world, "sample_world", interrupted)
    res = CliRunner().invoke(main, ["world", "sample", "--seed", "3", "--out", str(tmp_path / "w.json")])
    assert res.exit_code == 130 and "Interrupted" in res.output and "Aborted" not in res.output
    assert not (tmp_path / "w.json").exists()


def test_an_error_during_a_progress_bar_starts_on_its_own_line(tmp_path, monkeypatch):
    import rivervln.data.builder as builder
    from rivervln.errors import ConfigError

    def fails(job):
        raise ConfigError("the route could not be built")

    monkeypatch.setattr(builder, "_work", fails)
    res = CliRunner().invoke(main, ["dataset", "build", "--out", str(tmp_path / "d"), "--scale", "tiny"])
    assert res.exit_code == 1
    error = next(line for line in res.output.splitlines() if "ConfigError" in line)
    assert error.startswith("Error: ConfigError: the route could not be built"), res.output
    assert "building tiny" in res.output, "the bar was shown before the error"


def test_same_seed_same_file(tmp_path):
    runner = CliRunner()
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for p in (a, b):
        res = runner.invoke(main, ["world", "sample", "--seed", "9", "--family", "rural", "--out", str(p)])
        assert res.exit_code == 0
    assert a.read_bytes() == b.read_bytes()


def test_bad_world_file_is_a_clean_error(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "rivervln.world", "version": 7}')
    res = CliRunner().invoke(main, ["world", "show", str(bad), "--out", str(tmp_path / "x.png")])
    assert res.exit_code == 1
    assert "WorldFormatError" in res.output and "version" in res.output
    assert not (tmp_path / "x.png").exists()


def test_bench_list_and_console_script():
    res = CliRunner().invoke(main, ["bench", "--list"])
    assert res.exit_code == 0 and "dynamics_control_rtf" in res.output
    res = CliRunner().invoke(main, ["bench", "nope"])
    assert res.exit_code != 0
    proc = subprocess.run([sys.executable, "-m", "rivervln.cli", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "world" in proc.stdout


def test_render_frame_with_boxes(tmp_path):
    runner = CliRunner()
    world = tmp_path / "w.json"
    assert runner.invoke(main, ["world", "sample", "--seed", "3", "--out", str(world)]).exit_code == 0
    out, boxes = tmp_path / "f.png", tmp_path / "missing" / "boxes.json"  # --json into a folder not there yet
    res = runner.invoke(main, ["render", str(world), "--out", str(out), "--boxes", "--size", "320x180",
                               "--json", str(boxes), "--appearance-seed", "2"])
    assert res.exit_code == 0, res.output
    from PIL import Image

    assert Image.open(out).size == (320, 180)
    data = json.loads(boxes.read_text())
    assert data["size"] == [320, 180] and any(b["category"] == "bridge" for b in data["boxes"])
    res = runner.invoke(main, ["render", str(world), "--out", str(out), "--pose", "1,2"])
    assert res.exit_code != 0 and "X,Y,YAW" in res.output
    fresh = tmp_path / "g.png"
    for bad, code, says in ((["--pose", "nan,0,0"], 2, "finite"), (["--pose", "1,inf,0"], 2, "finite"),
                            (["--size", "100000x100000"], 1, "16 to 4096")):
        res = runner.invoke(main, ["render", str(world), "--out", str(fresh), *bad])
        assert res.exit_code == code and says in res.output, res.output
        assert not fresh.exists(), "nothing written"


@pytest.mark.parametrize("pose", ["1e300,0,0", "0,-1e300,0", "0,0,1e300", "200000,0,0", "0,0,1e18"])
def test_render_refuses_a_pose_far_outside_any_world_and_writes_nothing(tmp_path, pose):
    world = tmp_path / "w.json"
    assert CliRunner().invoke(main, ["world", "sample", "--seed", "3", "--out", str(world)]).exit_code == 0
    out = tmp_path / "f.png"
    res = CliRunner().invoke(main, ["render", str(world), "--out", str(out), "--pose", pose])
    assert res.exit_code == 2 and "within ±100000" in res.output and "Traceback" not in res.output, res.output
    assert not out.exists()


@pytest.mark.parametrize("pose", [(1e300, 0.0, 0.0), (0.0, 0.0, float("nan")), (1.0, 2.0), "1,2,3"])
def test_the_renderer_refuses_a_pose_it_cannot_draw(pose):
    from rivervln.errors import ConfigError
    from rivervln.sensors import Renderer
    from rivervln.world import sample_world

    with Renderer() as renderer:
        renderer.load_world(sample_world(3))
        with pytest.raises(ConfigError, match="a pose is three finite numbers"):
            renderer.render(pose)


def test_render_writes_its_frame_and_boxes_both_or_neither(tmp_path, monkeypatch):
    runner = CliRunner()
    world = tmp_path / "w.json"
    assert runner.invoke(main, ["world", "sample", "--seed", "3", "--out", str(world)]).exit_code == 0
    (tmp_path / "a-file").write_text("mine")
    old = tmp_path / "old.png"
    old.write_bytes(b"an earlier frame")
    boxes = tmp_path / "a-file" / "b.json"  # under a file: no folder can be made there
    for out in (tmp_path / "new" / "deeper" / "f.png", old):  # a frame in folders not there yet; over an old one
        res = runner.invoke(main, ["render", str(world), "--out", str(out), "--json", str(boxes)])
        assert res.exit_code == 1 and f"Error: OutputError: {boxes}: " in res.output, res.output
        assert "Traceback" not in res.output
    assert old.read_bytes() == b"an earlier frame", "the old frame is kept"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file", "old.png", "w.json"], "no frame, no folder made"
    res = runner.invoke(main, ["world", "sample", "--seed", "3", "--out", str(tmp_path / "a-file" / "w.json")])
    assert res.exit_code == 1 and "Error: OutputError: " in res.output, "a file where a folder goes: one line"


def test_a_world_with_a_bad_number_is_refused_by_every_world_command(tmp_path):
    world = tmp_path / "w.json"
    assert CliRunner().invoke(main, ["world", "sample", "--seed", "3", "--out", str(world)]).exit_code == 0
    data = json.loads(world.read_text())
    data["branches"][0]["points"][2] = [1e300, 0.0]  # `world show` used to run past 90 s on this
    world.write_text(json.dumps(data))
    for args in (["world", "show", str(world), "--out", str(tmp_path / "m.png")], ["world", "info", str(world)],
                 ["render", str(world), "--out", str(tmp_path / "f.png")]):
        res = CliRunner().invoke(main, args)
        assert res.exit_code == 1 and "branches[0].points[2][0] must be a finite number" in res.output, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.json"], "nothing written"


def test_learning_commands_are_listed_and_check_their_options(tmp_path):
    res = CliRunner().invoke(main, ["--help"])
    assert all(c in res.output for c in ("features", "train", "dagger"))
    (tmp_path / "d").mkdir()
    res = CliRunner().invoke(main, ["dagger", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "o"),
                                    "--betas", "x"])
    assert res.exit_code == 1 and "ConfigError" in res.output and "--betas" in res.output
    res = CliRunner().invoke(main, ["features", str(tmp_path), "--backbone", "resnet-50"])
    assert res.exit_code == 1 and "BackboneUnavailable" in res.output and "cols8" in res.output


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
                          st.text(max_size=3)), min_size=0, max_size=4),
       st.integers(-10, 10**6), st.integers(-10, 10**6))
def test_cli_numbers_are_finite_and_bounded_or_refused(values, width, height):
    import click

    from rivervln.cli.common import POSE_LIMIT
    from rivervln.cli.common import parse_pose as _parse_pose
    from rivervln.errors import ConfigError
    from rivervln.sensors import CameraModel

    text = ",".join(str(v) for v in values)
    try:
        pose = _parse_pose(text)
    except click.BadParameter:
        pose = None
    if pose is not None:
        assert len(pose) == 3 and all(math.isfinite(v) and abs(v) <= POSE_LIMIT for v in pose)
    try:
        camera = CameraModel.from_size(f"{width}x{height}")
    except ConfigError:
        return
    assert 16 <= camera.width <= 4096 and 16 <= camera.height <= 4096
