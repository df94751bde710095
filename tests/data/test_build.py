import json
import shutil

import numpy as np
import pytest

from rivervln.data import DatasetFormatError, RiverVLNDataset, build_dataset, future_increments, plan_routes
from rivervln.data.stats import dataset_stats, stats_markdown
from rivervln.geometry import waypoints_from_increments


def tree_bytes(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def build_bytes(root):
    """What a build writes (the shared ``tiny`` build may also hold caches other tests added: features)."""
    return {k: v for k, v in tree_bytes(root).items() if k == "dataset.json" or k.startswith(("routes/", "worlds/"))}


def test_kill_and_resume_is_byte_identical(tiny, tmp_path):
    other = tmp_path / "resumed"
    first = build_dataset(other, "tiny", seed=0, workers=1, progress=False, limit=2)
    assert first["complete"] is False and not (other / "dataset.json").exists()
    # a build killed in the middle of a route leaves a partial directory behind
    partial = other / ".partial" / "train_0002"
    (partial / "images").mkdir(parents=True)
    (partial / "images" / "00000.jpg").write_bytes(b"half a jpeg")
    build_dataset(other, "tiny", seed=0, workers=2, progress=False)
    assert not (other / ".partial").exists()
    assert tree_bytes(other) == build_bytes(tiny)
    mine = other / ".partial" / "notes.txt"  # not the builder's: a finished re-run leaves it alone
    mine.parent.mkdir()
    mine.write_text("keep me")
    (other / ".partial" / "train_0001").mkdir()  # the builder's own leftover goes
    build_dataset(other, "tiny", seed=0, workers=1, progress=False)
    assert mine.read_text() == "keep me" and not (other / ".partial" / "train_0001").exists()


def test_resume_refuses_another_build(tiny, tmp_path):
    """A re-run with another seed or scale over existing routes is refused, not mislabelled."""
    from rivervln.errors import ConfigError

    part = tmp_path / "part"
    build_dataset(part, "tiny", seed=0, workers=1, progress=False, limit=1)
    before = tree_bytes(part)
    with pytest.raises(ConfigError, match="seed"):
        build_dataset(part, "tiny", seed=1, workers=1, progress=False, limit=0)
    assert tree_bytes(part) == before, "nothing written by a refused resume"
    stray = tmp_path / "stray"
    shutil.copytree(part, stray)
    built = next((stray / "routes").iterdir())
    built.rename(built.with_name("train_0099"))  # a route a tiny build never plans (a bigger build's)
    with pytest.raises(ConfigError, match="train_0099.*does not plan.*new --out"):
        build_dataset(stray, "tiny", seed=0, workers=1, progress=False, limit=0)
    done = tmp_path / "done"
    done.mkdir()
    shutil.copy(tiny / "dataset.json", done / "dataset.json")
    with pytest.raises(ConfigError, match="'tiny' build of seed 0"):
        build_dataset(done, "tiny", seed=1, workers=1, progress=False, limit=0)
    assert build_dataset(part, "tiny", seed=0, workers=1, progress=False, limit=0)["complete"] is False


def test_dataset_contents(tiny):
    ds = RiverVLNDataset(tiny)
    specs = plan_routes("tiny")
    assert ds.route_ids() == [s.route_id for s in specs]
    for ep in ds.episodes():
        f = ep.frames
        assert len(ep.plans) == 4 and ep.n_frames > 20
        steps = np.hypot(np.diff(f["x"]), np.diff(f["y"]))
        assert np.median(steps) == pytest.approx(1.0, abs=0.15), "one frame per ~1 m of travel"
        assert np.all(np.diff(f["phase_index"]) >= 0)
        assert ep.image(0).shape == (288, 512, 3)
        flagged = 0
        for k in range(ep.n_frames):
            active = [b["object_id"] for b in ep.boxes(k) if b.get("active")]
            assert active in ([], [int(f["target_id"][k])]), "only the active target is flagged"
            flagged += len(active)
        assert flagged > ep.n_frames // 3
        # increments accumulate back to the recorded poses
        wp = waypoints_from_increments(np.stack([f["dx"][1:], f["dy"][1:], f["dyaw"][1:]], -1), ep.poses[0])
        assert np.allclose(wp[:, :2], ep.poses[1:, :2], atol=1e-6)
    test = ds.episodes("test-unseen")[0]
    assert test.world.family == "industrial"
    assert all(ep.world.family in ("urban", "rural") for ep in ds.episodes("train") + ds.episodes("val"))


def test_future_increments():
    poses = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.1], [3, 0.1, 0.1]], float)
    inc = future_increments(poses, 1)
    assert inc.shape == (6, 3)
    assert np.allclose(inc[0], [1, 0, 0.1])
    assert np.allclose(inc[2:], 0.0), "past the end the vessel is at rest"
    assert np.allclose(waypoints_from_increments(inc[:2], poses[1]), poses[2:4])


def test_stats_table(tiny):
    stats = dataset_stats(RiverVLNDataset(tiny))
    rows = stats["rows"]
    assert rows["total"]["routes"] == 5 and rows["total"]["instructions"] == 20
    assert rows["total"]["samples"] == 4 * rows["total"]["rgb"]
    assert stats["object_categories"] >= 10 and stats["grounding_boxes"] > 0
    md = stats_markdown(stats)
    assert "| Train | 3 |" in md and "Test-Unseen" in md and "108,336" in md


def test_loader_names_what_is_wrong(tiny, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(tiny, broken)
    manifest = json.loads((broken / "dataset.json").read_text())
    rid = manifest["splits"]["train"][0]
    (broken / "routes" / rid / "frames.parquet").write_bytes(b"not parquet")
    ds = RiverVLNDataset(broken)
    with pytest.raises(DatasetFormatError, match="corrupt frames"):
        _ = ds.episode(rid).frames
    other = manifest["splits"]["train"][1]
    (broken / "routes" / other / "images" / "00000.jpg").unlink()
    with pytest.raises(DatasetFormatError, match="missing image"):
        ds.episode(other).image(0)
    shutil.rmtree(broken / "routes" / manifest["splits"]["val"][0])
    with pytest.raises(DatasetFormatError, match="missing"):
        RiverVLNDataset(broken)
    manifest["version"] = 99
    (broken / "dataset.json").write_text(json.dumps(manifest))
    with pytest.raises(DatasetFormatError, match="version 99"):
        RiverVLNDataset(broken)
    with pytest.raises(DatasetFormatError, match="manifest"):
        RiverVLNDataset(tmp_path / "nowhere")


def test_bad_scale_and_missing_ray(tmp_path, monkeypatch):
    import builtins

    from rivervln.errors import ConfigError

    with pytest.raises(ConfigError, match="scale"):
        plan_routes("huge")
    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray":
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(ConfigError, match="rivervln\\[ray\\]"):
        build_dataset(tmp_path / "r", "tiny", executor="ray", progress=False)


def test_turn_sides_are_balanced_within_every_split():
    from rivervln.data.builder import long_turn_sides, plan_routes

    assert long_turn_sides(["l-turn", "l-turn", "r-turn", "long", "long", "long"]) == ["right", "left", "right"]
    for seed in (0, 1):
        for split in ("train", "val", "test-unseen"):
            specs = [s for s in plan_routes("paper", seed) if s.split == split]
            sides = [s.turn_side for s in specs if s.task == "long"]
            sides += ["left" for s in specs if s.task == "l-turn"] + ["right" for s in specs if s.task == "r-turn"]
            assert abs(sides.count("left") - sides.count("right")) <= 1, (seed, split)
            assert all(s.turn_side is None for s in specs if s.task != "long")
