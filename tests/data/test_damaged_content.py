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
    "nan summary length": (_episode(lambda e: e | {"summary": e["summary"] | {"length_m": float("nan")}}),
                           "summary.length_m must be a finite number"),
    "inf summary duration": (_episode(lambda e: e | {"summary": e["summary"] | {"duration_s": float("inf")}}),
                             "summary.duration_s must be a finite number"),
    "summary without frames": (_episode(lambda e: e | {"summary": {k: v for k, v in e["summary"].items()
                                                                   if k != "frames"}}), "summary.frames"),
    "summary frames as text": (_episode(lambda e: e | {"summary": e["summary"] | {"frames": "261"}}),
                               "summary.frames must be a whole number"),
    "summary phase names not a list": (_episode(lambda e: e | {"summary": e["summary"] | {"phase_names": 3}}),
                                       "summary.phase_names"),
    "summary counting other instructions": (_episode(lambda e: e | {"summary": e["summary"] | {"instructions": 9}}),
                                            "summary.instructions is 9"),
    "route without a terminal": (_episode(lambda e: e | {"route": {k: v for k, v in e["route"].items()
                                                                   if k != "terminal"}}),
                                 "route lacks \\['terminal'\\]"),
    "nan route point": (_episode(lambda e: e["route"]["terminal"].update(point=[float("nan"), 0.0]) or e),
                        "route.terminal.point must be a finite number"),
    "unknown sub-goal kind": (_episode(lambda e: e["route"]["subgoals"][0].update(kind="fly") or e),
                              "route.subgoals\\[0\\].kind"),
    "no route": (_episode(lambda e: {k: v for k, v in e.items() if k != "route"}), "lacks its 'route'"),
    "spec without a task": (_episode(lambda e: e | {"spec": {k: v for k, v in e["spec"].items() if k != "task"}}),
                            "spec must name its 'task'"),
    "source not an object": (_episode(lambda e: e | {"source": [1]}), "'source' must be an object"),
    "malformed plan": (_episode(lambda e: e["instructions"][1]["phases"][0].update(phase="fly") or e),
                       "instructions\\[1\\]: phase 0: 'fly'"),
    "phase_index out of range": (_column("phase_index", lambda n: [99] * n), "'phase_index' is not a phase"),
    "negative phase_index": (_column("phase_index", lambda n: [0] * (n - 1) + [-1]),
                             "'phase_index' is not a phase .* at frame \\d+"),
    "phase_index with nulls": (_frames(lambda t: t.set_column(t.schema.get_field_index("phase_index"), "phase_index",
                                                              pa.array([None] * t.num_rows, pa.int32()))),
                               "'phase_index' has empty \\(null\\) values"),
    "phase not its index's": (_column("phase", lambda n: ["stop-near-target"] * n), "'phase' is not the phase"),
    "negative time": (_column("t", lambda n: [-1.0] * n), "'t' is not a time"),
    "time going back": (_column("t", lambda n: [0.0, 5.0] + [1.0] * (n - 2)), "'t' goes back in time at frame 2"),
    "text where numbers go": (_column("x", lambda n: ["a"] * n), "'x' must hold numbers"),
    "image name with NUL": (_column("image", lambda n: ["a\x00b.jpg"] * n), "'image' is not a file name"),
    "deeply nested episode": (lambda r: (r / "episode.json").write_text("[" * 50_000 + "]" * 50_000), "nested"),
    "target naming no object of the world": (_column("target_id", lambda n: [99_999] * n),
                                             "'target_id' names no object of the route's world at frame 0"),
    "negative target": (_column("target_id", lambda n: [-1] * 5 + [-7] * (n - 5)),
                        "'target_id' is not an object id .* at frame 5"),
    "travel going back": (_frames(lambda t: t.set_column(t.schema.get_field_index("travel"), "travel", pa.array(
        [v - (500.0 if k >= 10 else 0.0) for k, v in enumerate(t.column("travel").to_pylist())]))),
                          "'travel' (is negative|goes back) at frame 10"),
    "frames all numbered 0": (_column("frame", lambda n: [0] * n),
                              "'frame' is not the frame's number \\(0 to n-1 in order\\) at frame 1"),
    "absurd x": (_column("x", lambda n: [0.0] * 3 + [1e300] * (n - 3)), "'x' is not a position within .* at frame 3"),
    "absurd y": (_column("y", lambda n: [0.0] * 3 + [2e5] * (n - 3)), "'y' is not a position within .* at frame 3"),
    "absurd yaw": (_column("yaw", lambda n: [0.0] * 3 + [1e300] * (n - 3)), "'yaw' is not a heading .* at frame 3"),
    "empty instruction": (_episode(lambda e: e["instructions"][0].update(instruction="") or e),
                          "instructions\\[0\\].instruction must be a non-empty text"),
    "blank instruction": (_episode(lambda e: e["instructions"][1].update(instruction="  ") or e),
                          "instructions\\[1\\].instruction must be a non-empty text"),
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
    for args in (["dataset", "stats", str(copy)],
                 ["dataset", "show", str(copy), ROUTE, "--out", str(copy.parent / "s.png")],
                 ["dataset", "verify", str(copy)]):
        res = CliRunner().invoke(main, args)
        assert res.exit_code == 1, (args, res.output)
        assert "Traceback" not in res.output and not isinstance(res.exception, (KeyError, TypeError, OSError)), \
            (args, res.output)
        assert any(line.startswith("Error: ") for line in res.output.splitlines()), (args, res.output)
    assert not (copy.parent / "s.png").exists()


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


@pytest.mark.parametrize("edit, says", [
    (lambda r: r.update(leaf=77), "route.leaf 77 is no branch of world"),
    (lambda r: r["subgoals"][0].update(target_id=99_999), "route.subgoals\\[0\\].target_id 99999 is no object"),
    (lambda r: r["terminal"].update(target_id=99_999, kind="stop-near-target"), "route.terminal.target_id 99999"),
])
def test_a_route_naming_what_its_world_lacks_is_named_where_it_meets_the_world(copy, edit, says):
    _episode(lambda e: edit(e["route"]) or e)(copy / "routes" / ROUTE)
    with pytest.raises(DatasetFormatError, match=says):
        _ = RiverVLNDataset(copy).episode(ROUTE).route
    res = CliRunner().invoke(main, ["eval", "language", str(copy), "--split", "val"])
    assert res.exit_code == 1 and "Error: DatasetFormatError: " in res.output and "Traceback" not in res.output, \
        res.output


@pytest.mark.parametrize("key, value", [("frames", 3), ("boxes", 1), ("phase_names", ["search", "stop"])])
def test_statistics_refuse_a_summary_that_miscounts_its_route(copy, key, value):
    _episode(lambda e: e | {"summary": e["summary"] | {key: value, "phases": 2 if key == "phase_names"
                                                       else e["summary"]["phases"]}})(copy / "routes" / ROUTE)
    res = CliRunner().invoke(main, ["dataset", "stats", str(copy)])
    assert res.exit_code == 1 and "Error: DatasetFormatError: " in res.output and f"summary.{key} is" in res.output, \
        res.output


def test_a_route_that_fails_to_draw_leaves_no_folder_and_no_open_figure(copy, tmp_path):
    import matplotlib.pyplot as plt

    _column("x", lambda n: [float("nan")] * n)(copy / "routes" / ROUTE)
    figures = len(plt.get_fignums())
    out = tmp_path / "new" / "s.png"
    res = CliRunner().invoke(main, ["dataset", "show", str(copy), ROUTE, "--out", str(out)])
    assert res.exit_code == 1 and "Error: DatasetFormatError: " in res.output, res.output
    assert not (tmp_path / "new").exists(), "no folder made for a figure that was never drawn"
    assert len(plt.get_fignums()) == figures, "the figure is closed"
