"""Each route folder is the route the manifest names: the episode file's own route id is its folder's name
and its split is the manifest's. The manifest is the authority on splits (the LeRobot export takes them
from it); a disagreement is a DatasetFormatError, and `dataset verify` proves both."""
import json
import shutil

import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.data import DatasetFormatError, RiverVLNDataset
from rivervln.data.integrity import sha256_file, verify_dataset


@pytest.fixture()
def copy(tiny, tmp_path):
    root = tmp_path / "d"
    shutil.copytree(tiny, root, ignore=shutil.ignore_patterns("features"))
    return root


def _manifest(root, change):
    path = root / "dataset.json"
    manifest = json.loads(path.read_text())
    change(manifest)
    path.write_text(json.dumps(manifest))


def _swap(root, a, b):
    """Route folders ``a`` and ``b`` swapped, and their checksums in the manifest with them."""
    (root / "routes" / a).rename(root / "routes" / "tmp")
    (root / "routes" / b).rename(root / "routes" / a)
    (root / "routes" / "tmp").rename(root / "routes" / b)

    def swap(m):
        m["episode_sha256"][a], m["episode_sha256"][b] = m["episode_sha256"][b], m["episode_sha256"][a]

    _manifest(root, swap)


def _edit_episode(root, rid, change):
    """Change route ``rid``'s episode.json and record its new checksum (an edit verify's checksums allow)."""
    path = root / "routes" / rid / "episode.json"
    meta = json.loads(path.read_text())
    change(meta)
    path.write_text(json.dumps(meta))
    _manifest(root, lambda m: m["episode_sha256"].__setitem__(rid, sha256_file(path)))


def _move_to_split(rid, split):
    def move(m):
        for ids in m["splits"].values():
            if rid in ids:
                ids.remove(rid)
        m["splits"][split].append(rid)

    return move


CASES = {  # -> (damage, what verify says about which folder)
    "two train routes swapped": (lambda r: _swap(r, "train_0000", "train_0001"),
                                 ["routes/train_0000: its episode.json is route train_0001",
                                  "routes/train_0001: its episode.json is route train_0000"]),
    "a train and a val route swapped": (lambda r: _swap(r, "train_0000", "val_0000"),
                                        ["routes/train_0000: its episode.json is route val_0000 of split val, "
                                         "the manifest lists it in split train"]),
    "a route listed in another split": (lambda r: _manifest(r, _move_to_split("val_0000", "train")),
                                        ["routes/val_0000: its episode.json is of split val, the manifest lists "
                                         "it in split train"]),
    "a spec of another split": (lambda r: _edit_episode(r, "val_0000", lambda m: m["spec"].update(split="train")),
                                ["routes/val_0000: its episode.json is of split train"]),
    "no route id recorded": (lambda r: _edit_episode(r, "val_0000", lambda m: m["summary"].pop("route_id")),
                             ["routes/val_0000: its episode.json records no route id"]),
    "no split recorded": (lambda r: _edit_episode(r, "val_0000", lambda m: (m["summary"].pop("split"),
                                                                            m.update(spec={}))),
                          ["routes/val_0000: its episode.json records no split"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_verify_proves_each_route_folder_is_the_route_the_manifest_names(copy, case):
    damage, said = CASES[case]
    damage(copy)
    report = verify_dataset(RiverVLNDataset(copy))
    assert not report.ok, f"{case}: verify passed"
    for line in said:
        assert any(line in p for p in report.problems), (line, report.problems)
    res = CliRunner().invoke(main, ["dataset", "verify", str(copy)])
    assert res.exit_code == 1 and "DatasetIntegrityError" in res.output, res.output


@pytest.mark.parametrize("case", ["two train routes swapped", "a train and a val route swapped",
                                  "a route listed in another split", "a spec of another split"])
def test_the_loader_refuses_a_route_folder_that_is_another_route(copy, case):
    CASES[case][0](copy)
    with pytest.raises(DatasetFormatError, match="routes/(train|val)_000[01]: its episode.json is"):
        [ep.meta for ep in RiverVLNDataset(copy).episodes()]
    res = CliRunner().invoke(main, ["dataset", "stats", str(copy)])
    assert res.exit_code == 1 and res.output.startswith("Error: DatasetFormatError: "), res.output


def _export(root, out):
    return CliRunner().invoke(main, ["dataset", "export", str(root), "--format", "lerobot", "--out", str(out),
                                     "--split", "val", "--split", "test-unseen", "--instructions", "first"])


def test_the_export_takes_each_split_from_the_manifest(copy, tmp_path):
    out = tmp_path / "lerobot"
    res = _export(copy, out)
    assert res.exit_code == 0, res.output
    assert json.loads((out / "meta" / "info.json").read_text())["splits"] == {"val": "0:1", "test-unseen": "1:2"}
    for rid in ("val_0000", "test-unseen_0000"):  # an episode file that records no split of its own is damaged
        _edit_episode(copy, rid, lambda m: (m.update(spec={}), m["summary"].pop("split")))
    res = _export(copy, tmp_path / "lerobot2")
    assert res.exit_code == 1 and res.output.startswith("Error: DatasetFormatError: ") and "split" in res.output
    assert not (tmp_path / "lerobot2").exists()


@pytest.mark.parametrize("field", ["spec", "summary"])
def test_the_export_refuses_a_split_the_episode_file_disagrees_on_and_leaves_nothing(copy, tmp_path, field):
    _edit_episode(copy, "test-unseen_0000", lambda m: m[field].update(split="train"))
    out = tmp_path / "lerobot"
    res = _export(copy, out)
    assert res.exit_code == 1 and res.output.startswith("Error: DatasetFormatError: ") and \
        "routes/test-unseen_0000: its episode.json is of split train, the manifest lists it in split test-unseen" \
        in res.output, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"], "no OUT, no OUT.partial"
