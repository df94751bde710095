"""Nothing a command did not make is overwritten, or taken as its own: a foreign manifest, a finished checkpoint,
a route folder or a world file no build made."""
import json
import shutil

import pytest

from rivervln.data import build_dataset
from rivervln.data.integrity import DatasetIntegrityError
from rivervln.errors import ConfigError
from rivervln.navigation.backbone_spec import POLICY_BACKBONE
from rivervln.navigation.policy_config import PolicyConfig
from rivervln.navigation.training import TrainConfig, train


@pytest.mark.parametrize("content", ['{"format": "someone-else", "scale": "tiny", "seed": 0}', "not json", "[1, 2]"])
def test_a_build_never_overwrites_a_dataset_json_it_did_not_write(tmp_path, content):
    out = tmp_path / "d"
    out.mkdir()
    (out / "dataset.json").write_text(content)
    with pytest.raises(ConfigError, match="not a rivervln dataset manifest"):
        build_dataset(out, "tiny", seed=0, progress=False)
    assert (out / "dataset.json").read_text() == content
    assert sorted(p.name for p in out.iterdir()) == ["dataset.json"], "nothing else written"


@pytest.mark.parametrize("present", [("model.pt", "config.json"), ("model.pt",), ("config.json",)])
def test_train_never_overwrites_a_checkpoint_it_did_not_write(tmp_path, present):
    out = tmp_path / "ck"
    out.mkdir()
    for name in present:
        (out / name).write_bytes(json.dumps({"mine": name}).encode())
    with pytest.raises(ConfigError, match="did not write"):
        train(tmp_path / "no-data", out, PolicyConfig.for_method("pgt-nav"), TrainConfig(), POLICY_BACKBONE, None,
              progress=False)
    for name in present:
        assert json.loads((out / name).read_text()) == {"mine": name}
    assert sorted(p.name for p in out.iterdir()) == sorted(present)


def _tree(root):
    return {p.relative_to(root).as_posix(): (p.read_bytes() if p.is_file() and not p.is_symlink() else "link")
            for p in sorted(root.rglob("*")) if p.is_file() or p.is_symlink()}


def _hand_made(tiny, route, kind):
    """What a user may leave where a build keeps route ``route`` (of ``tiny``'s plan)."""
    real = tiny / "routes" / route.name.removeprefix("r1_")  # a DAgger round's rollouts are named after their route
    if kind == "episode only":  # an episode.json of the planned spec and nothing else
        route.mkdir(parents=True)
        spec = json.loads((real / "episode.json").read_text())["spec"]
        (route / "episode.json").write_text(json.dumps({"spec": spec, "summary": {"route_id": route.name}}))
    elif kind == "copied episode.json":  # the real one, but none of its files
        route.mkdir(parents=True)
        shutil.copy(real / "episode.json", route / "episode.json")
    elif kind == "changed image":
        shutil.copytree(real, route)
        (route / "images" / "00003.jpg").write_bytes(b"my own picture")
    elif kind == "no episode.json":
        route.mkdir(parents=True)
        (route / "notes.txt").write_text("mine")
    elif kind == "file":
        route.parent.mkdir(parents=True)
        route.write_text("mine")
    elif kind == "link":
        route.parent.mkdir(parents=True)
        route.symlink_to(real, target_is_directory=True)


@pytest.mark.parametrize("kind", ["episode only", "copied episode.json", "changed image", "no episode.json", "file",
                                  "link"])
def test_a_resume_never_takes_a_route_folder_no_build_finished_as_finished(tiny, tmp_path, kind):
    out = tmp_path / "d"
    _hand_made(tiny, out / "routes" / "train_0000", kind)
    before = _tree(out)
    with pytest.raises(DatasetIntegrityError, match="routes/train_0000 is not a route this build finished.*delete"):
        build_dataset(out, "tiny", seed=0, progress=False)
    assert _tree(out) == before, "nothing written, nothing overwritten"


def test_a_resume_checks_finished_routes_against_the_manifest_too(tiny, tmp_path):
    out = tmp_path / "d"
    shutil.copytree(tiny, out, ignore=shutil.ignore_patterns("features"))
    episode = out / "routes" / "val_0000" / "episode.json"
    meta = json.loads(episode.read_text())
    meta["instructions"][0]["instruction"] = "Go wherever you like."  # its own checksums still hold
    episode.write_text(json.dumps(meta))
    with pytest.raises(DatasetIntegrityError, match="val_0000.*differs from the checksum in dataset.json"):
        build_dataset(out, "tiny", seed=0, progress=False)
    assert json.loads(episode.read_text()) == meta


def test_a_build_never_builds_on_a_world_file_it_did_not_make(tiny, tmp_path):
    seed = json.loads((tiny / "routes" / "train_0000" / "episode.json").read_text())["summary"]["world_seed"]
    out = tmp_path / "d"
    mine = out / "worlds" / f"world_{seed}.json"
    mine.parent.mkdir(parents=True)
    mine.write_text('{"my": "world"}')
    with pytest.raises(DatasetIntegrityError, match=f"world_{seed}.json is not world {seed}"):
        build_dataset(out, "tiny", seed=0, progress=False, limit=1)
    assert mine.read_text() == '{"my": "world"}'
    assert not (out / "routes").exists(), "no route built on it"


def test_a_dagger_round_never_takes_a_rollout_no_round_wrote_as_finished(tiny, tmp_path):
    from rivervln.evaluation.dagger import DaggerConfig, collect_round

    root = tmp_path / "rollouts" / "r1"
    _hand_made(tiny, root / "routes" / "r1_train_0000", "episode only")
    before = _tree(root)
    with pytest.raises(DatasetIntegrityError, match="r1_train_0000 is not a route this build finished"):
        collect_round(tiny, root, tmp_path / "no-learner", 1, DaggerConfig(rounds=1, workers=1), progress=False)
    assert _tree(root) == before
