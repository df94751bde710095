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


def _channels(mcap_path) -> dict:
    """The channels the file declares: topic -> its metadata."""
    from mcap.reader import make_reader

    with open(mcap_path, "rb") as f:
        return {c.topic: dict(c.metadata) for c in make_reader(f).get_summary().channels.values()}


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
    assert len(odom) == len(rec.trajectory) + 1 == len(got["/tf"]), "the track, and the start state at t = 0"
    t, start = odom[0]
    assert t == 0.0 and (start.pose.pose.position.x, start.pose.pose.position.y) == pytest.approx(
        tuple(rec.observations[0].pose[:2]), abs=1e-4), "odometry at the first frame's time and pose"
    for (t, msg), row in zip(odom[1::25], rec.trajectory[::25], strict=True):
        p = msg.pose.pose
        assert (p.position.x, p.position.y, t) == pytest.approx((row[0], row[1], row[6]), abs=1e-6)
        assert _yaw(p.orientation) == pytest.approx(math.remainder(row[2], 2 * math.pi), abs=1e-6)
        assert msg.twist.twist.linear.x == pytest.approx(row[3]) and msg.child_frame_id == "base_link"
        assert msg.header.frame_id == "odom"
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
    assert set(got) == set(TOPICS) - {"/path/predicted"}, "a route has no predictions"
    assert "/path/predicted" not in _channels(next((tmp_path / "bag").glob("*.mcap"))), "no channel without messages"
    assert "/path/predicted" not in (tmp_path / "bag" / "metadata.yaml").read_text()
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


def _matrix(transform) -> np.ndarray:
    """The 4x4 homogeneous matrix of a geometry_msgs/Transform."""
    q, p = transform.rotation, transform.translation
    x, y, z, w = q.x, q.y, q.z, q.w
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = p.x, p.y, p.z
    return m


def _stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _raw(mcap_path) -> list:
    """(topic, log time ns, message) of every message."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(mcap_path, "rb") as f:
        return [(c.topic, m.log_time, ros) for _, c, m, ros in
                make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]


@pytest.fixture(scope="module")
def route_bags(tiny, tmp_path_factory):
    """A dataset route exported on each time base: (its Episode, {base: .mcap}, (before, after) ns of the wall one)."""
    import time

    ep = RiverVLNDataset(tiny).episodes()[0]
    root, bags = tmp_path_factory.mktemp("route_bags"), {}
    for base in ("episode", "wall"):
        before = time.time_ns()
        res = CliRunner().invoke(main, ["export-mcap", str(tiny), "--route", ep.route_id, "--time-base", base,
                                        "--out", str(root / base)])
        assert res.exit_code == 0, res.output
        bags[base], wall = next((root / base).glob("*.mcap")), (before, time.time_ns())
    return ep, bags, wall


def test_a_route_bag_places_the_camera_in_the_scene_with_its_calibration(route_bags):
    from rivervln.sensors.camera import CameraModel

    ep, bags, _ = route_bags
    got = _read(bags["episode"])
    ((_, static),) = got["/tf_static"]
    fixed = {(x.header.frame_id, x.child_frame_id): _matrix(x.transform) for x in static.transforms}
    assert set(fixed) == {("map", "odom"), ("base_link", "camera"), ("camera", "camera_optical")}
    assert np.allclose(fixed[("map", "odom")], np.eye(4))
    cam = CameraModel.network()
    assert np.allclose(fixed[("base_link", "camera")][:3, 3], (cam.mount.x, cam.mount.y, cam.mount.z))
    optical = fixed[("camera", "camera_optical")][:3, :3]
    assert np.allclose(optical.T @ [1, 0, 0], [0, 0, 1]) and np.allclose(optical.T @ [0, 1, 0], [-1, 0, 0]) \
        and np.allclose(optical.T @ [0, 0, 1], [0, -1, 0]), "optical: z forward, x right, y down"
    qos = _channels(bags["episode"])["/tf_static"]["offered_qos_profiles"]
    assert "transient_local" in qos and "reliable" in qos, "latched, as tf2's static broadcaster offers it"

    infos, images = got["/camera/camera_info"], got["/camera/image/compressed"]
    assert len(infos) == len(images) == ep.n_frames
    tf = {int(round(t * 1e9)): msg.transforms[0] for t, msg in got["/tf"]}
    for k in (0, ep.n_frames // 2, ep.n_frames - 1):
        (t, info), (t_image, image) = infos[k], images[k]
        assert t == t_image and info.header.frame_id == image.header.frame_id == "camera_optical"
        assert (info.width, info.height, info.distortion_model) == (512, 288, "plumb_bob") and not np.any(info.d)
        K = np.asarray(info.k).reshape(3, 3)
        assert K[0, 0] == pytest.approx(256 / math.tan(math.radians(cam.hfov_deg) / 2)) == K[1, 1]
        assert cam.hfov_deg == pytest.approx(91.5, abs=0.1), "the paper's camera"
        assert np.allclose(np.asarray(info.p).reshape(3, 4)[:, :3], K) and np.allclose(info.r, np.eye(3).ravel())
        moving = tf[int(round(t * 1e9))]
        assert (moving.header.frame_id, moving.child_frame_id) == ("odom", "base_link")
        world_to_optical = np.linalg.inv(fixed[("map", "odom")] @ _matrix(moving.transform)
                                         @ fixed[("base_link", "camera")] @ fixed[("camera", "camera_optical")])
        pose = np.array([ep.frames[c][k] for c in ("x", "y", "yaw")], float)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        for ahead, left, up in ((20.0, 3.0, 0.5), (8.0, -2.0, -1.0), (40.0, 0.0, 4.0)):
            point = np.array([pose[0] + c * ahead - s * left, pose[1] + s * ahead + c * left, up])
            xyz = (world_to_optical @ [*point, 1.0])[:3]
            assert xyz[2] > 0, "the optical axis looks ahead"
            uv = (K @ xyz)[:2] / xyz[2]
            expected, depth = cam.project(pose, point)
            assert depth > 0 and uv == pytest.approx(expected - 0.5, abs=0.01), \
                "the bag's tf and CameraInfo put a point where the renderer's camera sees it"


def test_every_stamp_is_on_one_time_base_episode_or_wall(route_bags):
    ep, bags, (before, after) = route_bags
    stamps = {}
    for base, path in bags.items():
        messages = _raw(path)
        for topic, log_ns, msg in messages:
            headers = [x.header for x in msg.transforms] if topic.startswith("/tf") else \
                [msg.header] + [p.header for p in getattr(msg, "poses", [])] if hasattr(msg, "header") else []
            assert all(_stamp_ns(h) == log_ns for h in headers), f"{topic}: a header stamp is not its log time"
        stamps[base] = [(topic, log_ns) for topic, log_ns, _ in messages]
    start = stamps["wall"][0][1]
    assert stamps["episode"][0][1] == 0, "episode: the run's own time, from 0"
    assert before // 10**9 * 10**9 <= start <= after and start % 10**9 == 0, "wall: the export's wall-clock second"
    assert [(topic, ns + start) for topic, ns in stamps["episode"]] == stamps["wall"]
    frame_t = [ns for topic, ns in stamps["episode"] if topic == "/camera/image/compressed"]
    assert frame_t == [int(round(float(t) * 1e9)) for t in ep.frames["t"]]


@pytest.mark.parametrize("duration", ["long", float("nan"), 0.0, -3.0, None, True])
def test_a_route_whose_duration_is_not_a_time_is_refused(tiny, duration):
    from rivervln.evaluation.ros_export import route_log

    ep = RiverVLNDataset(tiny).episodes()[0]
    ep.meta["summary"]["duration_s"] = duration
    assert ep.meta["summary"]["duration_s"] is duration, "the loaded episode's meta, as route_log reads it"
    with pytest.raises(ExportError, match="duration_s"):
        route_log(ep)


@pytest.mark.parametrize("path, value, named", [
    (("observations", 2, "pose"), [1.0, 2.0], "observations\\[2\\]\\.pose is malformed"),
    (("observations", 2, "pose"), [[1.0, 2.0, 3.0]], "observations\\[2\\]\\.pose is malformed"),
    (("observations", 1, "grounded_box"), [0.1, 0.2, 0.3], "observations\\[1\\]\\.grounded_box is malformed"),
    (("observations", 1, "grounded_box"), 0.5, "observations\\[1\\]\\.grounded_box is malformed"),
    (("observations", 1, "t"), -1.0, "observations\\[1\\]\\.t must lie in \\[0, "),
    (("observations", 1, "t"), 1e300, "observations\\[1\\]\\.t must lie in \\[0, "),
    (("observations", 3, "t"), 0.0, "the observations' t goes back in time at entry 3"),
    (("observations", 1, "true_phase_index"), 99, "observations\\[1\\]\\.true_phase_index 99 is not a phase"),
    (("observations", 1, "detections"), "x", "observations\\[1\\]\\.detections must be of type int"),
    (("decisions", 1, "t"), -5.0, "decisions\\[1\\]\\.t must lie in"),
    (("decisions", 1, "anchor"), [1.0, 2.0], "decisions\\[1\\]\\.anchor is malformed"),
    (("decisions", 1, "waypoints"), [1.0, 2.0], "decisions\\[1\\]\\.waypoints is malformed"),
    (("decisions", 1, "path"), [[1, 2, 3], [4, 5, 6]], "decisions\\[1\\]\\.path is malformed"),
    (("trajectory", 2, 6), -3.0, "the trajectory's t goes back in time"),
    (("reference_path",), [], "reference_path is malformed"),
    (("duration_s",), -1.0, "duration_s must lie in"),
    (("world_seed",), "x", "world_seed must be a whole number"),
    (("observations",), [], "'observations' must be a non-empty list"),
], ids=["pose of 2", "nested pose", "box of 3", "box a number", "negative time", "huge time", "time going back",
        "phase index out of range", "detections as text", "negative decision time", "anchor of 2", "flat waypoints",
        "path of 3 columns", "track time going back", "empty reference", "negative duration", "seed as text",
        "no observations"])
def test_a_record_of_the_wrong_shape_or_time_is_named_not_a_traceback(episode, tmp_path, path, value, named):
    result, _ = episode
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_set(json.loads(json.dumps(result.record)), path, value)))
    res = CliRunner().invoke(main, ["export-mcap", str(bad), "--out", str(tmp_path / "b")])
    assert res.exit_code == 1 and res.output.startswith(f"Error: RecordFormatError: {bad}: "), res.output
    assert re.search(named, res.output), res.output
    assert not (tmp_path / "b").exists() and not (tmp_path / "b.partial").exists()


@pytest.mark.parametrize("edit, says", [
    (lambda log, frames: setattr(log, "frames", iter([frames[0], (-2.0, *frames[1][1:])])), "frame 1 is at t = -2.0"),
    (lambda log, frames: setattr(log, "frames", iter([(*frames[0][:4], np.ones(3))])), "frame 0 has a box of shape"),
    (lambda log, frames: log.decisions.insert(0, (-1.0, log.decisions[0][1])), "decision 0 is at t = -1.0"),
])
def test_the_bag_writer_refuses_a_stamp_before_the_run_or_a_box_of_another_shape(episode, tmp_path, edit, says):
    result, _ = episode
    with Renderer() as renderer:
        log = episode_log(dataclasses.replace(result.episode, observations=result.episode.observations[:2]), renderer)
        edit(log, list(log.frames))
        with pytest.raises(ExportError, match=says):
            write_bag(log, tmp_path / "b")
    assert not (tmp_path / "b").exists() and not (tmp_path / "b.partial").exists()


def test_a_linked_partial_folder_is_refused_and_nothing_is_deleted_through_it(episode, tmp_path):
    from rivervln.utils.folder_lock import PARTIAL_MARK

    _, root = episode
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / PARTIAL_MARK).write_text("1 export-mcap\n")
    (outside / "a.txt").write_text("keep me")
    (tmp_path / "bag.partial").symlink_to(outside, target_is_directory=True)
    res = CliRunner().invoke(main, ["export-mcap", str(root / "episode.json"), "--out", str(tmp_path / "bag")])
    assert res.exit_code == 1 and "Error: ConfigError:" in res.output and "link" in res.output, res.output
    assert sorted(p.name for p in outside.iterdir()) == [PARTIAL_MARK, "a.txt"]
    assert not (tmp_path / "bag").exists() and not (tmp_path / "bag").is_symlink()
