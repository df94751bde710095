"""Paths read from a frame table stay inside the route's images/: no absolute path, no `..`, no symlink out."""
import shutil

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.data import RiverVLNDataset
from rivervln.data.format import DatasetFormatError


@pytest.fixture()
def copy(tiny, tmp_path):
    root = tmp_path / "d"
    shutil.copytree(tiny, root)
    return root


def _set_image(root, rid, k, name):
    path = root / "routes" / rid / "frames.parquet"
    table = pq.read_table(path)
    images = table.column("image").to_pylist()
    images[k] = name
    pq.write_table(table.set_column(table.schema.get_field_index("image"), "image", pa.array(images)), path)


@pytest.mark.parametrize("name", ["../../../../etc/hostname", "/etc/hostname", "../episode.json", "a/../../x.jpg"])
def test_an_image_name_that_leaves_the_route_is_refused(copy, name):
    rid = RiverVLNDataset(copy).route_ids()[0]
    _set_image(copy, rid, 0, name)
    ep = RiverVLNDataset(copy).episode(rid)
    with pytest.raises(DatasetFormatError, match="leaves the dataset folder"):
        ep.image(0)
    assert ep.image(1).shape[2] == 3, "the other frames still read"
    res = CliRunner().invoke(main, ["dataset", "show", str(copy), rid, "--out", str(copy.parent / "show.png")])
    assert res.exit_code == 1 and "DatasetFormatError" in res.output and "leaves" in res.output, res.output
    res = CliRunner().invoke(main, ["export-mcap", str(copy), "--route", rid, "--out", str(copy.parent / "r.mcap")])
    assert res.exit_code == 1 and "leaves" in res.output and not (copy.parent / "r.mcap").exists(), res.output


def test_an_image_name_with_nul_or_a_loop_of_symlinks_is_named_not_a_traceback(copy):
    from rivervln.data.format import inside

    rid = RiverVLNDataset(copy).route_ids()[0]
    images = copy / "routes" / rid / "images"
    (images / "00000.jpg").unlink()
    (images / "00000.jpg").symlink_to("00000.jpg")  # a link to itself
    with pytest.raises(DatasetFormatError, match="frame 0's image '00000.jpg' is no usable path"):
        RiverVLNDataset(copy).episode(rid).image(0)
    with pytest.raises(DatasetFormatError, match="is no usable path"):
        inside(images, "a\x00b.jpg", "an image")
    res = CliRunner().invoke(main, ["dataset", "show", str(copy), rid, "--out", str(copy.parent / "show.png")])
    assert res.exit_code == 1 and "Error: DatasetFormatError: " in res.output and "no usable path" in res.output, \
        res.output


def test_a_world_path_with_nul_is_named_not_a_traceback(copy):
    import json

    rid = RiverVLNDataset(copy).route_ids()[0]
    path = copy / "routes" / rid / "episode.json"
    path.write_text(json.dumps(json.loads(path.read_text()) | {"world": "worlds/a\x00b.json"}))
    with pytest.raises(DatasetFormatError, match="episode.json: world .* is no usable path \\(embedded null byte\\)"):
        _ = RiverVLNDataset(copy).episode(rid).world
    res = CliRunner().invoke(main, ["dataset", "show", str(copy), rid, "--out", str(copy.parent / "show.png")])
    assert res.exit_code == 1 and "Error: DatasetFormatError: " in res.output, res.output
    assert not (copy.parent / "show.png").exists()


def test_an_image_that_is_a_symlink_out_of_the_dataset_is_refused(copy, tmp_path):
    rid = RiverVLNDataset(copy).route_ids()[0]
    image = copy / "routes" / rid / "images" / "00000.jpg"
    outside = tmp_path / "elsewhere.jpg"
    shutil.copy(image, outside)
    image.unlink()
    image.symlink_to(outside)
    with pytest.raises(DatasetFormatError, match="leaves the dataset folder"):
        RiverVLNDataset(copy).episode(rid).image(0)


@pytest.mark.parametrize("what", ["route folder", "frames.parquet", "episode.json", "images"])
def test_a_route_folder_or_its_tables_as_symlinks_out_of_the_dataset_are_refused(copy, tmp_path, what):
    rid = RiverVLNDataset(copy).route_ids()[-1]
    route = copy / "routes" / rid
    link = route if what == "route folder" else route / what
    outside = tmp_path / "elsewhere" / link.name
    outside.parent.mkdir()
    shutil.move(link, outside)
    link.symlink_to(outside, target_is_directory=outside.is_dir())
    with pytest.raises(DatasetFormatError, match="leaves the dataset folder"):
        RiverVLNDataset(copy)
    for args in (["dataset", "stats", str(copy)], ["dataset", "verify", str(copy)],
                 ["export-mcap", str(copy), "--route", rid, "--out", str(copy.parent / "r.mcap")]):
        res = CliRunner().invoke(main, args)
        assert res.exit_code == 1 and "DatasetFormatError" in res.output and "leaves" in res.output, (args, res.output)
    link.unlink()
    shutil.move(outside, link)
    assert rid in RiverVLNDataset(copy).route_ids(), "moved back, the route loads again"


def test_a_routes_folder_that_is_a_symlink_out_of_the_dataset_is_refused(copy, tmp_path):
    outside = tmp_path / "routes_elsewhere"
    shutil.move(copy / "routes", outside)
    (copy / "routes").symlink_to(outside, target_is_directory=True)
    with pytest.raises(DatasetFormatError, match="leaves the dataset folder"):
        RiverVLNDataset(copy)


def test_an_unknown_route_is_named_not_a_traceback(copy):
    from rivervln.data.loader import UnknownRoute

    with pytest.raises(UnknownRoute, match="no route 'nope'") as info:
        RiverVLNDataset(copy).episode("nope")
    assert isinstance(info.value, KeyError), "still a KeyError for callers that catch one"
    res = CliRunner().invoke(main, ["export-mcap", str(copy), "--route", "nope", "--out", str(copy.parent / "m")])
    assert res.exit_code == 1 and "UnknownRoute" in res.output and "Traceback" not in res.output, res.output
    assert not (copy.parent / "m").exists()


@pytest.mark.parametrize("command", [["dataset", "stats"], ["dataset", "verify"]])
def test_a_world_path_that_leaves_the_dataset_is_refused_by_every_command_that_reads_the_episode(copy, command):
    import json

    rid = RiverVLNDataset(copy).route_ids()[0]
    path = copy / "routes" / rid / "episode.json"
    data = json.loads(path.read_text())
    shutil.copy(copy / data["world"], copy.parent / "w.json")  # the same world, only out of the dataset
    path.write_text(json.dumps(data | {"world": "worlds/../../w.json"}))
    res = CliRunner().invoke(main, [*command, str(copy)])
    assert res.exit_code == 1 and "leaves the dataset folder" in res.output, res.output
    with pytest.raises(DatasetFormatError, match="world 'worlds/../../w.json' leaves the dataset folder"):
        _ = RiverVLNDataset(copy).episode(rid).meta
