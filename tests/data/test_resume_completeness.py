"""A resumed build reuses a finished route only where a build vouches for its episode.json from outside the
route's folder: its record of the finished route until the manifest is written, the manifest's checksum
after. A route's own checksums vouch only for its other files: an instruction edited in episode.json
between an interrupted build and its resume was kept, and `dataset verify` then passed."""

import json
import shutil

import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.data import build_dataset
from rivervln.data.finished_routes import record_path
from rivervln.data.integrity import DatasetIntegrityError


def _tree(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """A build interrupted after its first route: no dataset.json yet."""
    out = tmp_path_factory.mktemp("interrupted") / "d"
    assert build_dataset(out, "tiny", seed=0, progress=False, limit=1)["complete"] is False
    assert not (out / "dataset.json").exists() and (out / "routes" / "train_0000" / "episode.json").is_file()
    return out


def test_a_route_edited_before_the_manifest_is_refused_on_resume(interrupted, tmp_path):
    out = tmp_path / "d"
    shutil.copytree(interrupted, out)
    episode = out / "routes" / "train_0000" / "episode.json"
    meta = json.loads(episode.read_text())
    said = meta["instructions"][0]["instruction"]
    meta["instructions"][0]["instruction"] = said.replace("left", "right") if "left" in said else said + " Turn right."
    episode.write_text(json.dumps(meta))  # its files, its world and their checksums all as the build left them
    before = _tree(out)
    res = CliRunner().invoke(main, ["dataset", "build", "--out", str(out), "--scale", "tiny"])
    assert res.exit_code == 1 and res.output.startswith("Error: DatasetIntegrityError: "), res.output
    assert len(res.output.strip().splitlines()) == 1 and "Traceback" not in res.output
    assert f"{out / 'routes' / 'train_0000'} is not a route this build finished" in res.output
    assert "differs from the checksum in the build's record of the finished route" in res.output
    assert f"delete {out / 'routes' / 'train_0000'}" in res.output
    assert _tree(out) == before, "nothing written, nothing overwritten, no manifest"


def test_an_unchanged_route_is_reused_and_its_record_goes_with_the_manifest(interrupted, tmp_path):
    out = tmp_path / "d"
    shutil.copytree(interrupted, out)
    route = _tree(out / "routes" / "train_0000")
    assert build_dataset(out, "tiny", seed=0, progress=False, limit=0)["complete"] is False, "reused, not refused"
    assert _tree(out / "routes" / "train_0000") == route
    assert record_path(out, "train_0000").is_file(), "vouched for until the manifest is written"


@pytest.mark.parametrize("record", ["garbage", "another route's", "a folder", "none"])
def test_a_route_no_record_vouches_for_is_refused(interrupted, tmp_path, record):
    out = tmp_path / "d"
    shutil.copytree(interrupted, out)
    path = record_path(out, "train_0000")
    if record == "garbage":
        path.write_text("{not json")
    elif record == "another route's":
        path.write_text(json.dumps({"route_id": "train_0001",
                                    "episode_sha256": json.loads(path.read_text())["episode_sha256"]}))
    elif record == "a folder":
        path.unlink()
        path.mkdir()
    else:
        path.unlink()
    with pytest.raises(DatasetIntegrityError, match="train_0000 is not a route this build finished.*no build "
                                                    "recorded its checksum"):
        build_dataset(out, "tiny", seed=0, progress=False, limit=0)


def test_a_finished_route_copied_with_its_world_from_another_build_is_refused(tiny, tmp_path):
    """Every file, the world and their checksums whole: but no build of this --out finished it."""
    out = tmp_path / "d"
    real = tiny / "routes" / "train_0000"
    shutil.copytree(real, out / "routes" / "train_0000")
    world = json.loads((real / "episode.json").read_text())["world"]
    (out / world).parent.mkdir(parents=True)
    shutil.copy(tiny / world, out / world)
    before = _tree(out)
    with pytest.raises(DatasetIntegrityError, match="train_0000 is not a route this build finished.*no build "
                                                    "recorded its checksum"):
        build_dataset(out, "tiny", seed=0, progress=False, limit=0)
    assert _tree(out) == before


def test_a_build_killed_between_its_record_and_its_rename_builds_the_route_again(interrupted, tmp_path):
    out = tmp_path / "d"
    shutil.copytree(interrupted, out)
    built = _tree(out / "routes" / "train_0000")
    (out / "routes" / "train_0000").rename(out / ".partial" / "train_0000")  # recorded, never renamed into place
    build_dataset(out, "tiny", seed=0, progress=False, limit=1)
    assert _tree(out / "routes" / "train_0000") == built, "the same route, byte for byte"
