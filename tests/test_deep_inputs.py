"""Input nested too deeply to parse names the file it was read from, wherever it is read (it was one
line, `Error: InputTooDeep: an input is nested too deeply`, naming none)."""

import json

import pytest
from click.testing import CliRunner

from rivervln.cli import main

DEEP = "[" * 50_000 + "]" * 50_000  # json.loads raises RecursionError


def _one_line(res, name: str, *says: str) -> None:
    assert res.exit_code == 1, res.output
    line = res.output.strip().splitlines()[-1]
    assert line.startswith(f"Error: {name}: ") and "Traceback" not in res.output, res.output
    assert "an input is nested" not in line, "the file is named"
    for text in says:
        assert text in line, (text, res.output)


def test_a_deep_world_file_is_named(tmp_path):
    world = tmp_path / "w.json"
    world.write_text(DEEP)
    for args in (["world", "info", str(world)], ["render", str(world), "--out", str(tmp_path / "f.png")]):
        _one_line(CliRunner().invoke(main, args), "WorldFormatError", f"{world}: nested too deeply")
    assert not (tmp_path / "f.png").exists()


def test_a_deep_checkpoint_config_is_named(tmp_path):
    """The checkpoint's reader names the file itself."""
    ck = tmp_path / "ck"
    ck.mkdir()
    (ck / "config.json").write_text(DEEP)
    res = CliRunner().invoke(main, ["demo", "--checkpoint", str(ck), "--out", str(tmp_path / "demo")])
    _one_line(res, "CheckpointError", f"{ck / 'config.json'} is nested too deeply")


def test_a_deep_instruction_set_line_is_named(tmp_path):
    path = tmp_path / "set.jsonl"
    path.write_text(json.dumps({"id": "a", "instruction": "Stop.", "goals": None}) + "\n" + DEEP + "\n")
    res = CliRunner().invoke(main, ["eval", "instructions", str(path)])
    _one_line(res, "InstructionSetError", f"{path}, line 2: nested too deeply")


@pytest.mark.parametrize("where", ["dataset.json", "routes/train_0000/episode.json"])
def test_a_deep_file_in_a_resumed_build_is_named(tmp_path, where):
    out = tmp_path / "d"
    (out / where).parent.mkdir(parents=True)
    (out / where).write_text(DEEP)
    res = CliRunner().invoke(main, ["dataset", "build", "--out", str(out), "--scale", "tiny"])
    if where == "dataset.json":
        _one_line(res, "ConfigError", f"{out / where} is not a rivervln dataset manifest")
    else:
        _one_line(res, "DatasetIntegrityError", f"{out / 'routes' / 'train_0000'} is not a route this build finished")
    assert (out / where).read_text() == DEEP
