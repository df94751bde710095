"""No command writes two of its outputs to one path, or an output over (or into) one of its inputs: the
same path however spelled (./x, a link to its folder, a hard link) is refused before anything is written."""
import os

import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.cli.common import OutPath
from test_cli_outputs import _commands  # every command of a click group, with its path


def _tree(root):
    return {p.relative_to(root).as_posix(): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    path = tmp_path_factory.mktemp("world") / "w.json"
    assert CliRunner().invoke(main, ["world", "sample", "--seed", "1", "--out", str(path)]).exit_code == 0
    return path


def _refused(args, tmp_path, *names):
    before = _tree(tmp_path)
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 1 and res.output.startswith("Error: ConfigError: "), res.output
    assert len(res.output.strip().splitlines()) == 1 and all(n in res.output for n in names), res.output
    assert _tree(tmp_path) == before, "refused before anything is written"


def _spellings(tmp_path):
    """One path spelled four ways: as is, with ./, through a link to its folder, and a hard link to it."""
    (tmp_path / "link").symlink_to(tmp_path, target_is_directory=True)
    (tmp_path / "x.png").write_bytes(b"mine")
    os.link(tmp_path / "x.png", tmp_path / "hard.png")
    return [str(tmp_path / "x.png"), f"{tmp_path}/./x.png", str(tmp_path / "link" / "x.png"),
            str(tmp_path / "hard.png")]


@pytest.mark.parametrize("k", range(4))
def test_render_refuses_one_path_for_its_frame_and_its_boxes(world, tmp_path, k):
    other = _spellings(tmp_path)[k]
    _refused(["render", str(world), "--size", "64x36", "--out", str(tmp_path / "x.png"), "--json", other], tmp_path,
             "--out and --json", "one output would replace the other")


@pytest.mark.parametrize("option", ["--out", "--json"])
def test_render_refuses_an_output_over_its_world(world, tmp_path, option):
    args = ["render", str(world), "--size", "64x36", "--out", str(tmp_path / "f.png")]
    args = [*args, "--json", str(world)] if option == "--json" else [*args[:-1], str(world)]
    before = world.read_bytes()
    _refused(args, tmp_path, f"WORLD_FILE and {option}", "over its input")
    assert world.read_bytes() == before


def test_world_show_refuses_to_draw_over_its_world(world, tmp_path):
    before = world.read_bytes()
    _refused(["world", "show", str(world), "--out", str(world)], tmp_path, "WORLD_FILE and --out")
    assert world.read_bytes() == before


@pytest.fixture()
def folder(tmp_path):
    path = tmp_path / "mine"
    path.mkdir()
    (path / "notes.txt").write_text("mine")
    return path


@pytest.mark.parametrize("args", [
    ["train", "--data", "{F}", "--out", "{F}"], ["train", "--data", "{T}", "--extra-data", "{F}", "--out", "{F}"],
    ["train", "--data", "{T}", "--init", "{F}", "--out", "{F}/."], ["dagger", "--data", "{F}", "--out", "{F}"],
    ["dagger", "--data", "{T}", "--init", "{F}", "--out", "{F}"],
    ["eval", "closed-loop", "--methods", "straight", "--tasks", "left", "--trials", "1", "--workers", "1",
     "--checkpoint", "{F}", "--out", "{F}"],
    ["eval", "instruction-swap", "--trials", "1", "--workers", "1", "--checkpoint", "{F}", "--out", "{F}"],
    ["demo", "--checkpoint", "{F}", "--out", "{F}"]])
def test_no_command_writes_its_output_into_its_input_folder(tiny, tmp_path, folder, args):
    args = [a.replace("{F}", str(folder)).replace("{T}", str(tiny)) for a in args]
    _refused(args, tmp_path, "and --out", str(folder), "into its input")


def test_every_command_with_two_outputs_has_them_checked():
    """Each option a command writes to is an OutPath (what the check knows as an output)."""
    writers = [(path, p) for path, cmd in _commands(main) for p in cmd.params
               if set(getattr(p, "opts", [])) & {"--out", "--json"}]
    assert all(isinstance(p.type, OutPath) for _, p in writers), [" ".join(path) for path, p in writers
                                                                   if not isinstance(p.type, OutPath)]


@pytest.mark.parametrize("args", [
    ["dataset", "show", "{F}", "val_0000", "--out", "{F}/routes/val_0000/frames.parquet"],
    ["dataset", "show", "{F}", "val_0000", "--out", "{L}/notes.txt"],
    ["dataset", "export", "{F}", "--format", "lerobot", "--out", "{F}/export"],
    ["export-mcap", "{F}", "--route", "val_0000", "--out", "{F}/bag"],
    ["import-bag", "{F}", "--image-topic", "/i", "--odom-topic", "/o", "--instruction", "Stop.", "--out", "{F}/x"],
    ["eval", "offline", "--data", "{F}", "--out", "{F}/report.json"],
    ["eval", "offline", "--data", "{T}", "--runs", "{P}", "--out", "{F}/report.json"],
    ["eval", "sensitivity", "--data", "{F}", "--runs", "{P}", "--out", "{L}/s.json"],
    ["train", "--data", "{F}", "--out", "{F}/run"], ["train", "--data", "{T}", "--init", "{F}", "--out", "{F}/sub"],
    ["train", "--data", "{T}", "--extra-data", "{F}", "--out", "{L}/run"],
    ["dagger", "--data", "{F}", "--out", "{F}/dagger"],
    ["eval", "closed-loop", "--methods", "straight", "--tasks", "left", "--trials", "1", "--workers", "1",
     "--checkpoint", "{F}", "--out", "{F}/eval"],
    ["eval", "instruction-swap", "--trials", "1", "--workers", "1", "--checkpoint", "{F}", "--out", "{F}/swap"],
    ["demo", "--checkpoint", "{F}", "--out", "{F}/demo"]])
def test_no_command_writes_into_the_contents_of_an_input_folder(tiny, tmp_path, folder, args):
    """An output inside a dataset or checkpoint folder (or a folder of checkpoints' checkpoint) is one of
    its inputs' files: `dataset show D val_0000 --out D/routes/val_0000/frames.parquet` replaced the frame
    table with a PNG."""
    (tmp_path / "link").symlink_to(folder, target_is_directory=True)
    (tmp_path / "runs" / "mine").mkdir(parents=True)
    args = [a.replace("{F}", str(folder)).replace("{T}", str(tiny)).replace("{L}", str(tmp_path / "link"))
            .replace("{P}", str(tmp_path / "runs")) for a in args]
    if "--runs" in args and args[args.index("--runs") + 1] == str(tmp_path / "runs"):
        args[-1] = str(tmp_path / "runs" / "mine" / "report.json")  # inside one of the folder's checkpoints
        _refused(args, tmp_path, "--runs", str(tmp_path / "runs" / "mine"), "inside")
        return
    _refused(args, tmp_path, "--out", "inside", "write into its input")


def test_a_hard_link_to_a_file_of_an_input_folder_is_refused(tmp_path, folder):
    os.link(folder / "notes.txt", tmp_path / "hard.txt")
    _refused(["dataset", "show", str(folder), "val_0000", "--out", str(tmp_path / "hard.txt")], tmp_path,
             "--out", "notes.txt")
    assert (folder / "notes.txt").read_text() == "mine"


def test_show_refuses_to_draw_over_a_routes_frame_table(tiny, tmp_path):
    import shutil

    copy = tmp_path / "d"
    shutil.copytree(tiny, copy)
    table = copy / "routes" / "val_0000" / "frames.parquet"
    before = table.read_bytes()
    res = CliRunner().invoke(main, ["dataset", "show", str(copy), "val_0000", "--out", str(table)])
    assert res.exit_code == 1 and res.output.startswith("Error: ConfigError: "), res.output
    assert table.read_bytes() == before


def test_outputs_beside_an_input_folder_or_in_a_folder_of_checkpoints_are_allowed(tiny, tmp_path):
    runs = tmp_path / "runs"
    runs.mkdir()
    res = CliRunner().invoke(main, ["dataset", "show", str(tiny), "val_0000", "--out", str(tmp_path / "s.png")])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(main, ["eval", "offline", "--data", str(tiny), "--runs", str(runs),
                                    "--out", str(runs / "r.json")])
    assert "ConfigError" not in res.output, res.output
