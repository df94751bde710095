"""Damaged dataset content (frame tables, boxes, episode files, nesting) is a DatasetFormatError in the
loader and a one-line error in every command that reads it, never a traceback."""

import json
import os
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.data import DatasetFormatError, RiverVLNDataset

ROUTE = "val_0000"


def _frames(edit):
    def change(route):
        table = pq.read_table(route / "frames.parquet")
        pq.write_table(edit(table), route / "frames.parquet")
    return change


def _column(name, values):
    return _frames(lambda t: t.set_column(t.schema.get_field_index(name), name, pa.array(values(t.num_rows))))


def _episode(edit):
    def change(route):
        data = json.loads((route / "episode.json").read_text())
        (route / "episode.json").write_text(json.dumps(edit(data)))
    return change


def _first_box(edit):
    """Every frame's first grounding box changed by ``edit`` (frames without boxes kept)."""
    def change(boxes):
        listed = json.loads(boxes)
        if listed:
            edit(listed[0])
        return json.dumps(listed)
    return _frames(lambda t: t.set_column(t.schema.get_field_index("boxes"), "boxes",
                                          pa.array([change(b) for b in t.column("boxes").to_pylist()])))


def _replace_with_folder(route):
    (route / "episode.json").unlink()
    (route / "episode.json").mkdir()


CASES = {
    "no rows": (_frames(lambda t: t.slice(0, 0)), "no rows"),
    "nan pose": (_column("x", lambda n: [float("nan")] * n), "'x' is not finite"),
    "inf increment": (_column("dyaw", lambda n: [0.0] * (n - 1) + [float("inf")]), "'dyaw' is not finite"),
    "unknown phase": (_column("phase", lambda n: ["flying"] * n), "unknown phase"),
    "boxes not json": (_column("boxes", lambda n: ["{not json"] * n), "boxes are not JSON"),
    "boxes not a list": (_column("boxes", lambda n: ['{"a": 1}'] * n), "not a list of objects"),
    "nan bearing": (_first_box(lambda b: b.update(bearing=float("nan"))), "box 0: 'bearing' must be a finite"),
    "inf range": (_first_box(lambda b: b.update(range_m=float("inf"))), "'range_m' must be a finite number"),
    "nan box_norm": (_first_box(lambda b: b["box_norm"].__setitem__(2, float("nan"))),
                     "'box_norm' must be a list of 4 finite numbers"),
    "box without a bearing": (_first_box(lambda b: b.pop("bearing")), "lacks \\['bearing'\\]"),
    "no summary": (_episode(lambda e: {k: v for k, v in e.items() if k != "summary"}), "'summary'"),
    "no expert": (_episode(lambda e: {k: v for k, v in e.items() if k != "expert"}), "'expert'"),
    "instructions not a list": (_episode(lambda e: e | {"instructions": "go"}), "'instructions'"),
    "no instructions": (_episode(lambda e: e | {"instructions": []}), "'instructions'"),
    "episode file is a folder": (_replace_with_folder, "episode"),
    "deeply nested episode": (lambda r: (r / "episode.json").write_text("[" * 50_000 + "]" * 50_000), "nested"),
}


@pytest.fixture()
def copy(tiny, tmp_path):
    root = tmp_path / "d"
    shutil.copytree(tiny, root)
    return root


def _load_everything(root):
    ds = RiverVLNDataset(root)
    ep = ds.episode(ROUTE)
    _ = ep.meta, ep.plans, ep.n_frames
    for k in range(ep.n_frames):
        ep.boxes(k)


@pytest.mark.parametrize("name", CASES)
def test_damaged_content_is_named_by_the_loader_and_every_reader(copy, name):
    damage, says = CASES[name]
    damage(copy / "routes" / ROUTE)
    with pytest.raises(DatasetFormatError, match=says):
        _load_everything(copy)
    for args in (["dataset", "stats", str(copy)], ["dataset", "show", str(copy), ROUTE, "--out", str(copy / "s.png")],
                 ["dataset", "verify", str(copy)]):
        res = CliRunner().invoke(main, args)
        assert res.exit_code == 1, (args, res.output)
        assert "Traceback" not in res.output and not isinstance(res.exception, (KeyError, TypeError, OSError)), \
            (args, res.output)
        assert any(line.startswith("Error: ") for line in res.output.splitlines()), (args, res.output)
    assert not (copy / "s.png").exists()


def test_a_deeply_nested_manifest_is_named(copy):
    (copy / "dataset.json").write_text("{" * 3 + '"a":' + "[" * 50_000 + "]" * 50_000 + "}" * 3)
    with pytest.raises(DatasetFormatError, match="nested too deeply|corrupt"):
        RiverVLNDataset(copy)


def test_a_full_disk_or_read_only_folder_is_one_line_not_a_traceback(tmp_path, monkeypatch):
    import errno
    import pathlib

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))

    for method in ("write_bytes", "write_text"):
        monkeypatch.setattr(pathlib.Path, method, full)
    monkeypatch.setattr(os, "replace", lambda a, b: full(pathlib.Path(b)))
    res = CliRunner().invoke(main, ["world", "sample", "--seed", "3", "--out", str(tmp_path / "w.json")])
    assert res.exit_code == 1 and "Error: OutputError:" in res.output and "No space left" in res.output, res.output
    assert "Traceback" not in res.output
    assert np.all([not p.name.startswith("w.json") for p in tmp_path.iterdir()]), "nothing half-written"
