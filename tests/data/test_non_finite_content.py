"""NaN and infinities in a dataset's grounding boxes and expert paths are refused where they are read, by the
loader and by everything that writes them on (the LeRobot export and its stats, a route's MCAP bag), naming
the file and the field; nothing is written."""

import json
import re
import shutil

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.data import DatasetFormatError, RiverVLNDataset

ROUTE = "val_0000"


@pytest.fixture()
def copy(tiny, tmp_path):
    root = tmp_path / "d"
    shutil.copytree(tiny, root, ignore=shutil.ignore_patterns("features"))
    return root


def _nan_bearing(route, value=float("nan")):
    """The active target's bearing (the first frame that has one) replaced by ``value``."""
    table = pq.read_table(route / "frames.parquet")
    boxes = table.column("boxes").to_pylist()
    k = next(i for i, b in enumerate(boxes) if any(x.get("active") for x in json.loads(b)))
    listed = json.loads(boxes[k])
    next(x for x in listed if x.get("active"))["bearing"] = value
    boxes[k] = json.dumps(listed)
    pq.write_table(table.set_column(table.schema.get_field_index("boxes"), "boxes", pa.array(boxes)),
                   route / "frames.parquet")
    return k


def _episode(route, edit):
    data = json.loads((route / "episode.json").read_text())
    edit(data["expert"])
    (route / "episode.json").write_text(json.dumps(data))


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_a_non_finite_box_number_is_named_by_the_loader(copy, value):
    k = _nan_bearing(copy / "routes" / ROUTE, value)
    ep = RiverVLNDataset(copy).episode(ROUTE)
    with pytest.raises(DatasetFormatError, match=f"frames.parquet: frame {k}'s boxes: box \\d+: 'bearing' must be a "
                                                 "finite number"):
        ep.boxes(k)
    with pytest.raises(DatasetFormatError, match="'bearing'"):
        _ = ep.active_boxes


@pytest.mark.parametrize("field, width", [("reference_path", 2), ("trajectory_20hz", 6)])
def test_a_non_finite_expert_path_is_named_by_the_loader(copy, field, width):
    _episode(copy / "routes" / ROUTE, lambda e: e[field][4].__setitem__(1, float("nan")))
    ep = RiverVLNDataset(copy).episode(ROUTE)
    with pytest.raises(DatasetFormatError, match=f"episode.json: expert.{field} is not finite .*at row 4"):
        _ = ep.reference_path if width == 2 else ep.expert_states
    if field == "reference_path":  # the training targets are measured along it
        with pytest.raises(DatasetFormatError, match="expert.reference_path"):
            ep.targets(0)


def _lerobot(copy, out):
    pytest.importorskip("av")
    pytest.importorskip("pandas")
    return CliRunner().invoke(main, ["dataset", "export", str(copy), "--format", "lerobot", "--out", str(out),
                                     "--split", "val", "--instructions", "first"])


def _mcap(copy, out):
    pytest.importorskip("rosbags")
    return CliRunner().invoke(main, ["export-mcap", str(copy), "--route", ROUTE, "--out", str(out)])


@pytest.mark.parametrize("export", [_lerobot, _mcap])
@pytest.mark.parametrize("damage", ["box", "reference path"])
def test_the_exports_refuse_non_finite_content_and_write_nothing(copy, tmp_path, export, damage):
    route = copy / "routes" / ROUTE
    if damage == "box":
        _nan_bearing(route)
        says = "frames.parquet: frame \\d+'s boxes: box \\d+: 'bearing' must be a finite number"
    else:
        _episode(route, lambda e: e["reference_path"][2].__setitem__(0, float("inf")))
        says = "episode.json: expert.reference_path is not finite"
    out = tmp_path / "out"
    res = export(copy, out)
    assert res.exit_code == 1 and "Error: DatasetFormatError: " in res.output, res.output
    assert re.search(says, res.output), res.output
    assert "Traceback" not in res.output
    assert not out.exists() and not out.with_name("out.partial").exists(), "nothing written"
