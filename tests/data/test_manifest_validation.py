"""A manifest or episode file that is not what the builder writes gives a DatasetFormatError, through the
loader and every command that reads a dataset, and a path in a file never leaves the dataset."""
import json
import math
import shutil

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rivervln.cli import main
from rivervln.data import DatasetFormatError, RiverVLNDataset, build_dataset
from rivervln.errors import ConfigError


@pytest.fixture()
def copy(tiny, tmp_path):
    root = tmp_path / "d"
    shutil.copytree(tiny, root)
    return root


def _manifest(root, change):
    data = json.loads((root / "dataset.json").read_text())
    data = change(data)
    (root / "dataset.json").write_text(json.dumps(data))
    return data


BAD_MANIFESTS = [
    (lambda m: [], "expected a JSON object"),
    (lambda m: {k: v for k, v in m.items() if k != "splits"}, "'splits' must map"),
    (lambda m: {**m, "splits": {"train": "train_0000"}}, "'splits' must map"),
    (lambda m: {**m, "splits": {**m["splits"], "holdout": []}}, "unknown split"),
    (lambda m: {**m, "splits": {**m["splits"], "train": ["/etc"]}}, "not a plain folder name"),
    (lambda m: {**m, "splits": {**m["splits"], "train": ["../../outside"]}}, "not a plain folder name"),
    (lambda m: {**m, "splits": {**m["splits"], "train": [7]}}, "not a plain folder name"),
    (lambda m: {**m, "splits": {**m["splits"], "train": m["splits"]["train"] * 2}}, "twice in split train"),
    (lambda m: {**m, "splits": {**m["splits"], "val": m["splits"]["val"] + m["splits"]["train"][:1]}},
     "in splits train and val"),
]


@pytest.mark.parametrize("change, says", BAD_MANIFESTS, ids=[s for _, s in BAD_MANIFESTS])
def test_a_bad_manifest_is_named_by_the_loader_and_the_commands(copy, change, says):
    _manifest(copy, change)
    with pytest.raises(DatasetFormatError, match=says):
        RiverVLNDataset(copy)
    before = sorted(p.relative_to(copy) for p in copy.rglob("*"))
    for args in (["dataset", "stats", str(copy)], ["eval", "language", str(copy)], ["features", str(copy)],
                 ["dataset", "show", str(copy), "train_0000", "--out", str(copy.parent / "show.png")]):
        res = CliRunner().invoke(main, args)
        assert res.exit_code == 1 and "DatasetFormatError" in res.output and says in res.output, (args, res.output)
    assert sorted(p.relative_to(copy) for p in copy.rglob("*")) == before, "nothing written"


def test_an_episode_world_path_may_not_leave_the_dataset(copy, tmp_path):
    ds = RiverVLNDataset(copy)
    rid = ds.route_ids("train")[0]
    episode = copy / "routes" / rid / "episode.json"
    data = json.loads(episode.read_text())
    outside = tmp_path / "elsewhere.json"
    shutil.copy(copy / data["world"], outside)
    for bad in (str(outside), "../elsewhere.json", "worlds/../../elsewhere.json"):
        episode.write_text(json.dumps({**data, "world": bad}))
        with pytest.raises(DatasetFormatError, match="leaves the dataset folder"):
            _ = RiverVLNDataset(copy).episode(rid).world
    episode.write_text(json.dumps([data]))
    with pytest.raises(DatasetFormatError, match="not a rivervln.episode"):
        _ = RiverVLNDataset(copy).episode(rid).meta


def test_an_unreadable_manifest_is_named(copy):
    (copy / "dataset.json").unlink()
    (copy / "dataset.json").mkdir()  # a folder reads as an OSError for every user, root too
    with pytest.raises(DatasetFormatError, match="cannot read the dataset manifest"):
        RiverVLNDataset(copy)


@pytest.mark.parametrize("name", ["routes", "worlds", ".partial"])
def test_build_refuses_a_file_where_it_keeps_a_folder(tmp_path, name):
    out = tmp_path / "d"
    out.mkdir()
    (out / name).write_text("mine")
    with pytest.raises(ConfigError, match=f"{name} is a file"):
        build_dataset(out, "tiny", progress=False)
    assert sorted(p.name for p in out.iterdir()) == [name] and (out / name).read_text() == "mine"


JUNK = st.one_of(st.sampled_from([math.nan, math.inf, -1, 2**70, "", "/etc", "../..", None, True, [], {}]),
                 st.text(max_size=4), st.lists(st.text(max_size=3), max_size=2))


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_mutated_manifest_loads_or_is_named(copy, data):
    pristine = json.loads((copy / "dataset.json").read_text())
    bad = json.loads(json.dumps(pristine))
    target = data.draw(st.sampled_from(["format", "version", "splits", "splits.train", "splits.val.0", "scale"]))
    parent, key = bad, target
    if "." in target:
        *head, key = target.split(".")
        for part in head:
            parent = parent[part]
        key = int(key) if key.isdigit() else key
    parent[key] = data.draw(JUNK)
    (copy / "dataset.json").write_text(json.dumps(bad))
    try:
        ds = RiverVLNDataset(copy)
        for ep in ds.episodes():
            _ = ep.meta, ep.world
    except DatasetFormatError:
        pass
    finally:
        (copy / "dataset.json").write_text(json.dumps(pristine))
    assert sorted(p.name for p in copy.parent.iterdir()) == ["d"], "nothing written beside the dataset"


def test_a_link_left_in_the_partial_folder_is_removed_never_followed(tmp_path):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep.txt").write_text("mine")
    out = tmp_path / "d"
    (out / ".partial").mkdir(parents=True)
    (out / ".partial" / "train_0001").symlink_to(victim, target_is_directory=True)
    build_dataset(out, "tiny", progress=False)
    assert (victim / "keep.txt").read_text() == "mine" and sorted(p.name for p in victim.iterdir()) == ["keep.txt"]
    assert RiverVLNDataset(out).episode("train_0001").n_frames > 0


@pytest.mark.parametrize("folder", ["routes", "worlds", ".partial"])
def test_a_build_folder_that_is_a_link_out_of_the_dataset_is_refused_never_followed(tmp_path, folder):
    victim = tmp_path / "victim"
    (victim / "train_0000").mkdir(parents=True)
    (victim / "train_0000" / "precious.txt").write_text("mine")
    out = tmp_path / "d"
    out.mkdir()
    (out / folder).symlink_to(victim, target_is_directory=True)
    with pytest.raises(ConfigError, match="is a link"):
        build_dataset(out, "tiny", progress=False)
    assert sorted(p.name for p in victim.rglob("*")) == ["precious.txt", "train_0000"], "untouched"


def test_a_feature_cache_linked_out_of_the_dataset_is_refused(copy, tmp_path):
    from rivervln.perception.feature_cache import cache_features_of

    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.rmtree(copy / "features", ignore_errors=True)
    (copy / "features").symlink_to(outside, target_is_directory=True)
    with pytest.raises(DatasetFormatError, match="link out of the dataset"):
        cache_features_of(copy, "efficientnet-lite0-256x144", progress=False)
    assert not any(outside.iterdir())
