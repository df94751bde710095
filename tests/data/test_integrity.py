"""Checksums recorded at build time; `rivervln dataset verify`; the loader's verify-on-read."""
import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.data import RiverVLNDataset
from rivervln.data.integrity import DatasetIntegrityError, sha256_file, verify_dataset


@pytest.fixture()
def copy(tiny, tmp_path):
    root = tmp_path / "d"
    shutil.copytree(tiny, root)
    return root


def _flip(path, offsets=(600, 900, 1500)):
    data = bytearray(path.read_bytes())
    for k in offsets:
        data[k] ^= 0x5A
    path.write_bytes(bytes(data))


def test_the_build_records_a_checksum_of_every_file(tiny):
    ds = RiverVLNDataset(tiny)
    ep = ds.episodes("train")[0]
    files = ep.meta["files"]
    assert "frames.parquet" in files and sum(n.startswith("images/") for n in files) == ep.n_frames
    assert all(sha256_file(ep.dir / n) == h for n, h in files.items())
    assert ep.meta["world_sha256"] == sha256_file(tiny / ep.meta["world"])
    assert ds.manifest["episode_sha256"][ep.route_id] == sha256_file(ep.dir / "episode.json")
    report = verify_dataset(ds)
    assert report.ok and report.routes == len(ds.route_ids()) and report.files > 5 * 10, report.summary()


def test_verify_finds_flipped_bytes_missing_and_extra_files(copy):
    ds = RiverVLNDataset(copy)
    a, b, c = ds.route_ids()[:3]
    _flip(copy / "routes" / a / "images" / "00003.jpg")
    (copy / "routes" / b / "images" / "00001.jpg").unlink()
    (copy / "routes" / c / "notes.txt").write_text("mine")
    res = CliRunner().invoke(main, ["dataset", "verify", str(copy)])
    assert res.exit_code == 1 and "DatasetIntegrityError" in res.output and "3 problem(s)" in res.output, res.output
    assert f"{a}/images/00003.jpg: contents differ" in res.output
    assert f"{b}/images/00001.jpg: missing" in res.output and f"{c}/notes.txt: not written by the build" in res.output


def test_verify_finds_a_changed_episode_and_world(copy):
    ds = RiverVLNDataset(copy)
    rid = ds.route_ids()[0]
    episode = copy / "routes" / rid / "episode.json"
    data = json.loads(episode.read_text())
    data["summary"]["frames"] += 1
    episode.write_text(json.dumps(data))
    world = copy / data["world"]
    world.write_text(world.read_text().replace('"seed"', '"seed" ', 1))
    problems = verify_dataset(RiverVLNDataset(copy)).problems
    assert any(rid in p and "differs from the checksum in dataset.json" in p for p in problems)
    assert any(data["world"] in p and "differs from the checksum" in p for p in problems)


def test_the_loader_verifies_on_request(copy):
    ds = RiverVLNDataset(copy)
    ep = ds.episodes("train")[0]
    image = copy / "routes" / ep.route_id / "images" / "00002.jpg"
    clean = ep.image(2)
    _flip(image)
    damaged = RiverVLNDataset(copy).episode(ep.route_id).image(2)  # without verify: decodes silently
    assert damaged.shape == clean.shape and np.mean(damaged != clean) > 0.01
    checked = RiverVLNDataset(copy, verify=True).episode(ep.route_id)
    assert checked.n_frames == ep.n_frames and checked.world.seed == ep.world.seed
    np.testing.assert_array_equal(checked.image(1), ep.image(1))
    with pytest.raises(DatasetIntegrityError, match="00002.jpg: contents differ"):
        checked.image(2)
    _flip(copy / "routes" / ep.route_id / "frames.parquet", (200, 300, 400))
    with pytest.raises(DatasetIntegrityError, match="frames.parquet: contents differ"):
        _ = RiverVLNDataset(copy, verify=True).episode(ep.route_id).frames


def test_a_dataset_built_before_checksums_says_so(copy):
    manifest = json.loads((copy / "dataset.json").read_text())
    del manifest["episode_sha256"]
    (copy / "dataset.json").write_text(json.dumps(manifest))
    with pytest.raises(DatasetIntegrityError, match="no checksum recorded"):
        _ = RiverVLNDataset(copy, verify=True).episodes()[0].meta
    assert "no episode checksums recorded" in verify_dataset(RiverVLNDataset(copy)).problems[0]


def test_verify_does_not_follow_a_world_path_out_of_the_dataset(copy, tmp_path):
    ds = RiverVLNDataset(copy)
    rid = ds.route_ids()[0]
    episode = copy / "routes" / rid / "episode.json"
    data = json.loads(episode.read_text())
    episode.write_text(json.dumps({**data, "world": "../../elsewhere.json"}))
    problems = verify_dataset(RiverVLNDataset(copy)).problems
    assert any("leaves the dataset folder" in p for p in problems), problems


def _rewrite_records(root, rid, drop_images=(), frames=None):
    """Record a route as a racing second writer left it: images gone and their checksums with them,
    the manifest re-signed, so every remaining checksum matches."""
    from rivervln.data.integrity import folder_checksums

    folder = root / "routes" / rid
    for name in drop_images:
        (folder / "images" / name).unlink()
    episode = folder / "episode.json"
    data = json.loads(episode.read_text())
    data["files"] = folder_checksums(folder)
    if frames is not None:
        data["summary"]["frames"] = frames
    episode.write_text(json.dumps(data))
    manifest = json.loads((root / "dataset.json").read_text())
    manifest["episode_sha256"][rid] = sha256_file(episode)
    (root / "dataset.json").write_text(json.dumps(manifest))


def test_verify_proves_completeness_not_only_unchanged_checksums(copy):
    ds = RiverVLNDataset(copy)
    a, b = ds.route_ids()[:2]
    _rewrite_records(copy, a, drop_images=("00004.jpg", "00005.jpg"))
    n = ds.episode(b).n_frames
    _rewrite_records(copy, b, frames=n + 3)
    report = verify_dataset(RiverVLNDataset(copy))
    assert not report.ok
    assert any(a in p and "2 of the frame table's" in p and "00004.jpg" in p for p in report.problems), report.problems
    assert any(b in p and f"{n} frames, the episode records {n + 3}" in p for p in report.problems), report.problems
    frames = copy / "routes" / a / "frames.parquet"
    frames.unlink()
    _rewrite_records(copy, a)
    assert any(a in p and "frames.parquet: not recorded" in p for p in verify_dataset(RiverVLNDataset(copy)).problems)


def test_verify_names_route_folders_and_checksums_the_splits_do_not_list(copy):
    manifest = json.loads((copy / "dataset.json").read_text())
    (val,) = manifest["splits"]["val"][:1]
    manifest["splits"]["val"] = []  # the route folder and its episode_sha256 entry kept
    (copy / "dataset.json").write_text(json.dumps(manifest))
    res = CliRunner().invoke(main, ["dataset", "verify", str(copy)])
    assert res.exit_code == 1 and "DatasetIntegrityError" in res.output, res.output
    assert f"routes/{val}: a route folder no split of dataset.json lists" in res.output, res.output
    assert f"episode_sha256 records {val!r}, a route no split lists" in res.output, res.output
    del manifest["episode_sha256"][val]
    (copy / "dataset.json").write_text(json.dumps(manifest))
    problems = verify_dataset(RiverVLNDataset(copy)).problems
    assert len(problems) == 1 and "no split of dataset.json lists" in problems[0], problems
    shutil.rmtree(copy / "routes" / val)
    (copy / "routes" / "stray.txt").write_text("x")
    problems = verify_dataset(RiverVLNDataset(copy)).problems
    assert len(problems) == 1 and "routes/stray.txt" in problems[0], problems
    (copy / "routes" / "stray.txt").unlink()
    assert verify_dataset(RiverVLNDataset(copy)).problems == []
