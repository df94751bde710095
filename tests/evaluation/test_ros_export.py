"""export-mcap round trips: written with rosbags, read back here with another library (mcap + mcap-ros2)."""

import dataclasses
import io
import json
import math
import re
from collections import defaultdict

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from rivervln.cli import main
from rivervln.closed_loop import ClosedLoopConfig, EpisodeSpec, Scenario, run_episode
from rivervln.closed_loop.agent import StraightAgent
from rivervln.data import RiverVLNDataset, RouteSpec
from rivervln.evaluation.ros_export import TOPICS, ExportError, episode_log, write_bag
from rivervln.sensors import Renderer

ADD, REMOVE = 0, 1  # visualization_msgs/ImageMarker actions
SPEC = EpisodeSpec(RouteSpec(0, "val", 2, "left", ("urban", "rural"), "train"), 0, 1)


def _read(mcap_path) -> dict:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = defaultdict(list)
    with open(mcap_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, ros in reader.iter_decoded_messages():
            assert schema.name == TOPICS[channel.topic] and schema.encoding == "ros2msg"
            out[channel.topic].append((message.log_time / 1e9, ros))
    return out


def _failing():
    raise RuntimeError("disk full")
    yield


def _yaw(q) -> float:
    return 2 * math.atan2(q.z, q.w)


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """A short closed-loop episode with its images, its record as JSON on disk and its bag."""
    root = tmp_path_factory.mktemp("episode")
    with Renderer() as renderer:
        result = run_episode(Scenario(SPEC), StraightAgent(), renderer,
                             ClosedLoopConfig(time_limit_factor=0.15, record_images=True))
    (root / "episode.json").write_text(json.dumps(result.record))
    res = CliRunner().invoke(main, ["export-mcap", str(root / "episode.json"), "--out", str(root / "bag")])
    assert res.exit_code == 0, res.output
    return result, root


def test_an_episode_bag_holds_its_run_in_standard_messages(episode):
    result, root = episode
    rec = result.episode
    got = _read(next((root / "bag").glob("*.mcap")))
    assert set(got) == set(TOPICS) and (root / "bag" / "metadata.yaml").exists()
    images = got["/camera/image/compressed"]
    assert len(images) == len(rec.observations) == len(got["/phase"]) == len(got["/camera/grounding"])
    for (t, msg), obs, seen in zip(images, rec.observations, result.images, strict=True):
        assert msg.format == "jpeg" and t == pytest.approx(obs.t, abs=1e-6)
        decoded = np.asarray(Image.open(io.BytesIO(bytes(msg.data))).convert("RGB"))
        diff = np.abs(decoded.astype(int) - seen)
        assert diff.mean() < 0.3 and (diff == 0).mean() > 0.9, "rendered again: the frame the agent saw, up to " \
            "the record's pose rounding"
    odom = got["/odom"]
    assert len(odom) == len(rec.trajectory) == len(got["/tf"])
    for (t, msg), row in zip(odom[::25], rec.trajectory[::25], strict=True):
        p = msg.pose.pose
        assert (p.position.x, p.position.y, t) == pytest.approx((row[0], row[1], row[6]), abs=1e-6)
        assert _yaw(p.orientation) == pytest.approx(math.remainder(row[2], 2 * math.pi), abs=1e-6)
        assert msg.twist.twist.linear.x == pytest.approx(row[3]) and msg.child_frame_id == "base_link"
    predicted = got["/path/predicted"]
    assert len(predicted) == len(rec.decisions) and len(predicted[0][1].poses) == 6
    first = np.asarray(rec.decisions[0]["waypoints"])[:, :2]
    assert np.allclose([(p.pose.position.x, p.pose.position.y) for p in predicted[0][1].poses], first)
    assert got["/instruction"][0][1].data == rec.instruction
    assert [m.data for _, m in got["/phase/true"]] == [o.true_phase for o in rec.observations]
    executed = got["/path/executed"][-1][1].poses
    assert (executed[-1].pose.position.x, executed[-1].pose.position.y) == pytest.approx(tuple(rec.trajectory[-1, :2]))


def test_a_dataset_route_bag_carries_the_stored_frames_and_the_oracle(tiny, tmp_path):
    ep = RiverVLNDataset(tiny).episodes()[0]
    res = CliRunner().invoke(main, ["export-mcap", str(tiny), "--route", ep.route_id, "--instruction", "1",
                                    "--out", str(tmp_path / "bag")])
    assert res.exit_code == 0, res.output
    got = _read(next((tmp_path / "bag").glob("*.mcap")))
    images = got["/camera/image/compressed"]
    assert len(images) == ep.n_frames
    stored = (ep.dir / "images" / str(ep.frames["image"][3])).read_bytes()
    assert bytes(images[3][1].data) == stored, "the stored JPEG, not a re-encoding"
    assert [m.data for _, m in got["/phase"]] == [str(p) for p in ep.frames["phase"]]
    assert got["/instruction"][0][1].data == ep.plans[1].instruction
    active = [k for k in range(ep.n_frames) if any(b.get("active") for b in ep.boxes(k))]
    markers = [m for _, m in got["/camera/grounding"]]
    assert active and all(markers[k].action == ADD and len(markers[k].points) == 4 for k in active)
    assert all(m.action == REMOVE for k, m in enumerate(markers) if k not in active)


def test_bad_sources_and_outputs_are_named_and_leave_nothing(episode, tiny, tmp_path):
    result, root = episode
    with pytest.raises(ExportError, match="exists"):
        write_bag(None, root / "bag")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(result.record | {"colour": "red"}))
    res = CliRunner().invoke(main, ["export-mcap", str(bad), "--out", str(tmp_path / "b1")])
    assert res.exit_code == 1 and "RecordFormatError" in res.output and not (tmp_path / "b1").exists()
    res = CliRunner().invoke(main, ["export-mcap", str(tiny), "--out", str(tmp_path / "b2")])
    assert res.exit_code == 2 and "--route" in res.output and not (tmp_path / "b2").exists()
    res = CliRunner().invoke(main, ["export-mcap", str(tiny), "--route", "val_9999", "--out", str(tmp_path / "b3")])
    assert res.exit_code == 1 and not (tmp_path / "b3").exists()
    broken = dataclasses.replace(result.episode, observations=result.episode.observations[:1])
    with Renderer() as renderer:
        log = episode_log(broken, renderer)
        log.frames = _failing()  # a failure while writing
        with pytest.raises(RuntimeError, match="disk full"):
            write_bag(log, tmp_path / "b4")
    assert not (tmp_path / "b4").exists(), "a failed write leaves no half-written bag"


def test_a_record_with_nan_poses_is_refused_before_a_bag_is_written(episode, tmp_path):
    result, _ = episode
    record = json.loads(json.dumps(result.record))
    record["trajectory"][3][0] = float("nan")
    bad = tmp_path / "nan.json"
    bad.write_text(json.dumps(record))
    res = CliRunner().invoke(main, ["export-mcap", str(bad), "--out", str(tmp_path / "b")])
    assert res.exit_code == 1 and "NaN or infinite" in res.output and "row 3" in res.output, res.output
    assert not (tmp_path / "b").exists()


def test_a_bag_is_built_aside_and_a_killed_exports_leftovers_do_not_block_the_next(episode, tmp_path):
    from rivervln.utils.folder_lock import PARTIAL_MARK, exclusive_folder

    result, root = episode
    with Renderer() as renderer:
        log = episode_log(result.episode, renderer)
        log.frames = _failing()
        with pytest.raises(RuntimeError, match="disk full"):
            write_bag(log, tmp_path / "bag")
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "neither the bag nor its .partial is left"
    killed = tmp_path / "bag.partial"  # what a killed export leaves: its mark and a half-written bag
    (killed / "bag").mkdir(parents=True)
    (killed / PARTIAL_MARK).write_text("12345 export-mcap\n")
    (killed / "bag" / "bag_0.mcap").write_bytes(b"\x89MCAP0\r\n half")
    res = CliRunner().invoke(main, ["export-mcap", str(root / "episode.json"), "--out", str(tmp_path / "bag")])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]
    assert sorted(p.name for p in (tmp_path / "bag").iterdir()) == ["bag.mcap", "metadata.yaml"]
    assert _read(tmp_path / "bag" / "bag.mcap")["/camera/image/compressed"], "the re-run's bag is whole"
    with exclusive_folder(tmp_path / "other.partial", "export-mcap"):  # a second writer at work
        res = CliRunner().invoke(main, ["export-mcap", str(root / "episode.json"), "--out", str(tmp_path / "other")])
    assert res.exit_code == 1 and "FolderBusyError" in res.output and not (tmp_path / "other").exists()


def _set(record, path, value):
    """``record`` with the leaf at ``path`` (keys and indices) set to ``value``."""
    here = record
    for key in path[:-1]:
        here = here[key]
    here[path[-1]] = value
    return record


@pytest.mark.parametrize("path, named", [
    (("observations", 3, "t"), "observations\\[3\\]\\.t"),
    (("observations", 2, "pose", 1), "observations\\[2\\]\\.pose"),
    (("decisions", 1, "waypoints", 2, 0), "decisions\\[1\\]\\.waypoints"),
    (("decisions", 0, "t"), "decisions\\[0\\]\\.t"),
    (("reference_path", 5, 1), "reference_path"),
    (("duration_s",), "duration_s"),
], ids=["observation time", "observation pose", "decision waypoints", "decision time", "reference path", "duration"])
@pytest.mark.parametrize("value", [float("nan"), float("inf")], ids=["nan", "inf"])
def test_non_finite_numbers_anywhere_a_bag_reads_them_are_refused_naming_file_and_field(episode, tmp_path, path,
                                                                                       named, value):
    result, _ = episode
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_set(json.loads(json.dumps(result.record)), path, value)))
    res = CliRunner().invoke(main, ["export-mcap", str(bad), "--out", str(tmp_path / "b")])
    assert res.exit_code == 1 and "Traceback" not in res.output, res.output
    assert res.output.startswith(f"Error: RecordFormatError: {bad}: ") and "NaN or infinite" in res.output, res.output
    assert re.search(named, res.output), res.output
    assert not (tmp_path / "b").exists() and not (tmp_path / "b.partial").exists()


def test_a_run_log_with_a_non_finite_frame_time_writes_no_bag(episode, tmp_path):
    result, _ = episode
    with Renderer() as renderer:
        log = episode_log(dataclasses.replace(result.episode, observations=result.episode.observations[:3]), renderer)
        frames = list(log.frames)
        log.frames = iter([frames[0], (float("nan"), *frames[1][1:]), frames[2]])
        with pytest.raises(ExportError, match="frame 1 holds NaN"):
            write_bag(log, tmp_path / "b")
    assert not (tmp_path / "b").exists() and not (tmp_path / "b.partial").exists()
