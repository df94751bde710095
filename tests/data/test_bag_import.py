"""import-bag on bags the test writes itself: a rosbag2 folder (rosbags) with compressed images and a
bare .mcap (mcap-ros2-support) with raw BGR images of another size; then eval offline scores on it."""


import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from rivervln.cli import main
from rivervln.data import DatasetFormatError, RiverVLNDataset
from rivervln.data.bag_import import BagImportError, frame_picks, import_bag
from rivervln.language import decompose

ODOM, CAMERA, PHASE = "/wamv/odom", "/wamv/front_camera/image", "/wamv/phase"


def _messages(ep, ts, raw_images: bool):
    """A tiny route's run as (topic, msgtype, t ns, message): 20 Hz odometry, the frames, the phases."""
    T = ts.types
    states = np.asarray(ep.meta["expert"]["trajectory_20hz"])
    stamp = lambda t: T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round((t % 1) * 1e9)))  # noqa: E731
    header = lambda t, f: T["std_msgs/msg/Header"](stamp=stamp(t), frame_id=f)  # noqa: E731
    vec = lambda x, y, z: T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))  # noqa: E731
    t0 = 1_700_000_000.0  # a real run's clock
    for k, (x, y, yaw, u, v, r) in enumerate(states):
        t = t0 + k / 20
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                           orientation=T["geometry_msgs/msg/Quaternion"](
                                               x=0.0, y=0.0, z=np.sin(yaw / 2), w=np.cos(yaw / 2)))
        yield ODOM, "nav_msgs/msg/Odometry", t, T["nav_msgs/msg/Odometry"](
            header=header(t, "odom"), child_frame_id="wamv/base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=vec(u, v, 0), angular=vec(0, 0, r)), covariance=np.zeros(36)))
    f = ep.frames
    for k in range(ep.n_frames):
        t = t0 + float(f["t"][k])
        if raw_images:
            bgr = np.asarray(Image.fromarray(ep.image(k)).resize((640, 360)))[..., ::-1]
            yield CAMERA, "sensor_msgs/msg/Image", t, T["sensor_msgs/msg/Image"](
                header=header(t, "camera"), height=360, width=640, encoding="bgr8", is_bigendian=0, step=640 * 3,
                data=np.ascontiguousarray(bgr).reshape(-1))
        else:
            data = (ep.dir / "images" / str(f["image"][k])).read_bytes()
            yield CAMERA, "sensor_msgs/msg/CompressedImage", t, T["sensor_msgs/msg/CompressedImage"](
                header=header(t, "camera"), format="jpeg", data=np.frombuffer(data, np.uint8))
        yield PHASE, "std_msgs/msg/String", t - 0.01, T["std_msgs/msg/String"](data=str(f["phase"][k]))


def _rosbag2(ep, path, edit=None, raw_images: bool = False):
    """The run as a rosbag2 folder; ``edit(messages, typestore)`` may change the message list first."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    messages = list(_messages(ep, ts, raw_images))
    if edit is not None:
        messages = edit(messages, ts)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for topic, kind, t, msg in sorted(messages, key=lambda m: m[2]):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, kind, typestore=ts)
            w.write(conns[topic], int(t * 1e9), ts.serialize_cdr(msg, kind))
    return path


def _bare_mcap(ep, path):
    from mcap_ros2.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    with open(path, "wb") as f:
        writer, schemas = Writer(f), {}
        for topic, kind, t, msg in sorted(_messages(ep, ts, True), key=lambda m: m[2]):
            if kind not in schemas:
                name = kind.replace("/msg/", "/")
                schemas[kind] = writer.register_msgdef(name, ts.generate_msgdef(kind, ros_version=2)[0])
            ns = int(t * 1e9)
            writer.write_message(topic, schemas[kind], _as_dict(msg), log_time=ns, publish_time=ns)
        writer.finish()
    return path


def _as_dict(msg):
    """A rosbags message as the plain dicts mcap-ros2-support encodes."""
    if hasattr(msg, "__dataclass_fields__"):
        return {k: _as_dict(getattr(msg, k)) for k in msg.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(msg, np.ndarray):
        return bytes(msg) if msg.dtype == np.uint8 else msg.tolist()
    if isinstance(msg, list):
        return [_as_dict(m) for m in msg]
    return msg


@pytest.fixture(scope="module")
def run(tiny):
    return RiverVLNDataset(tiny).episodes("val")[0]


def test_a_rosbag2_run_becomes_a_route_of_its_frames_poses_and_phases(run, tmp_path):
    bag = _rosbag2(run, tmp_path / "run_bag")
    res = CliRunner().invoke(main, ["import-bag", str(bag), "--image-topic", CAMERA, "--odom-topic", ODOM,
                                    "--phase-topic", PHASE, "--instruction", run.plans[0].instruction,
                                    "--out", str(tmp_path / "imported")])
    assert res.exit_code == 0, res.output
    ds = RiverVLNDataset(tmp_path / "imported", verify=True)
    (ep,) = ds.episodes("test-unseen")
    assert ep.n_frames == run.n_frames, "the route's own frames, a metre apart, every one kept"
    n = ep.n_frames
    assert np.asarray(ep.frames["t"]) == pytest.approx(np.asarray(run.frames["t"]), abs=1e-6), \
        "times from the first odometry message of a run on a 2023 clock"
    assert np.abs(ep.poses[:n, :2] - run.poses[:n, :2]).max() < 0.05
    assert list(ep.frames["phase"][:n]) == list(run.frames["phase"][:n]), "phases from the phase topic"
    diff = np.abs(ep.image(3).astype(int) - run.image(3)).mean()
    assert diff < 3, f"the frame, stored again as JPEG (mean difference {diff:.1f})"
    assert ep.meta["world"] is None and ep.meta["source"]["phases"] == "topic"
    with pytest.raises(DatasetFormatError, match="imported run .* has no world"):
        _ = ep.world
    assert ep.plans[0] == decompose(run.plans[0].instruction)
    assert np.isfinite(ep.intent_targets).all() and ep.intent_targets[0, :, 0].sum() > 3, "targets: the run's own track"


def test_a_bare_mcap_with_raw_images_imports_and_eval_offline_scores_every_shipped_method_on_it(run, tmp_path):
    """The bring-your-own-bag flow exactly as docs/ecosystem.md gives it: import-bag, features, eval offline."""
    from rivervln.evaluation.offline import NAMES

    bag = _bare_mcap(run, tmp_path / "run.mcap")
    res = CliRunner().invoke(main, ["import-bag", str(bag), "--image-topic", CAMERA, "--odom-topic", ODOM,
                                    "--instruction", run.plans[1].instruction, "--out", str(tmp_path / "imported")])
    assert res.exit_code == 0, res.output
    (ep,) = RiverVLNDataset(tmp_path / "imported").episodes("test-unseen")
    assert ep.image(0).shape == (288, 512, 3) and set(ep.frames["phase"]) == {ep.plans[0].phases[0].phase}
    assert ep.meta["source"]["phases"] == "unlabelled"
    res = CliRunner().invoke(main, ["features", str(tmp_path / "imported")])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(main, ["eval", "offline", "--data", str(tmp_path / "imported"), "--split", "test-unseen"])
    assert res.exit_code == 0, res.output
    rows = [line for line in res.output.splitlines() if line.startswith("| ") and "---" not in line]
    assert all(any(f"| {label} |" in row for row in rows) for label in NAMES.values()), res.output


def test_bags_it_cannot_use_are_named_and_leave_nothing(run, tmp_path):
    bag = _rosbag2(run, tmp_path / "run_bag")
    plan = decompose(run.plans[0].instruction)
    with pytest.raises(BagImportError, match="no topic /camera"):
        import_bag(bag, tmp_path / "a", "/camera", ODOM, plan)
    with pytest.raises(BagImportError, match="is nav_msgs/msg/Odometry, expected sensor_msgs"):
        import_bag(bag, tmp_path / "b", ODOM, ODOM, plan)
    (tmp_path / "junk.bag").write_bytes(b"not a bag at all")
    with pytest.raises(BagImportError, match="cannot read"):
        import_bag(tmp_path / "junk.bag", tmp_path / "c", CAMERA, ODOM, plan)
    res = CliRunner().invoke(main, ["import-bag", str(bag), "--image-topic", CAMERA, "--odom-topic", ODOM,
                                    "--instruction", "fly to the moon", "--out", str(tmp_path / "d")])
    assert res.exit_code == 1 and "UnreadableInstruction" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk.bag", "run_bag"], "nothing half-written"


def _odometry_edit(k: int, dx: float = 0.0, dt: float = 0.0, nan: bool = False):
    """An edit moving odometry message ``k`` by ``dx`` m in x and ``dt`` s in time (or making x NaN)."""
    import dataclasses

    def edit(messages, ts):
        odom = [i for i, m in enumerate(messages) if m[0] == ODOM]
        i = odom[k]
        topic, kind, t, msg = messages[i]
        pose = msg.pose.pose
        x = float("nan") if nan else pose.position.x + dx
        point = dataclasses.replace(pose.position, x=x)
        msg = dataclasses.replace(msg, pose=dataclasses.replace(
            msg.pose, pose=dataclasses.replace(pose, position=point)))
        messages[i] = (topic, kind, t + dt, msg)
        return messages
    return edit


def _image_edit(k: int, kind: str):
    """An edit breaking image message ``k``: ``"empty"`` (a 0x0 raw image), ``"short"`` (fewer bytes than
    its size says) or ``"corrupt"`` (compressed bytes that are no JPEG)."""
    def edit(messages, ts):
        T = ts.types
        i = [i for i, m in enumerate(messages) if m[0] == CAMERA][k]
        topic, msgtype, t, msg = messages[i]
        if kind == "corrupt":
            msg = T["sensor_msgs/msg/CompressedImage"](header=msg.header, format="jpeg",
                                                        data=np.frombuffer(b"\xff\xd8 not really a jpeg", np.uint8))
        else:
            h, w = (0, 0) if kind == "empty" else (360, 640)
            data = np.zeros(0 if kind == "empty" else 1000, np.uint8)
            msg = T["sensor_msgs/msg/Image"](header=msg.header, height=h, width=w, encoding="bgr8",
                                             is_bigendian=0, step=w * 3, data=data)
        messages[i] = (topic, msgtype, t, msg)
        return messages
    return edit


@pytest.mark.parametrize("name, edit, match", [
    ("glitch", _odometry_edit(30, dx=1e7), "position glitch"),
    ("small glitch", _odometry_edit(30, dx=40.0), "position glitch"),
    ("clock jump", _odometry_edit(-1, dt=1e5), "clock jump"),
    ("nan", _odometry_edit(12, nan=True), "non-finite"),
])
def test_odometry_no_vessel_can_produce_is_refused_before_anything_is_written(run, tmp_path, name, edit, match):
    bag = _rosbag2(run, tmp_path / "bag", edit=edit)
    with pytest.raises(BagImportError, match=match):
        import_bag(bag, tmp_path / "out", CAMERA, ODOM, decompose(run.plans[0].instruction))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


@pytest.mark.parametrize("kind, raw, match", [("empty", True, "0x0"), ("short", True, "bytes"),
                                               ("corrupt", False, "does not decode")])
def test_images_that_are_empty_or_broken_are_named(run, tmp_path, kind, raw, match):
    bag = _rosbag2(run, tmp_path / "bag", edit=_image_edit(3, kind), raw_images=raw)
    res = CliRunner().invoke(main, ["import-bag", str(bag), "--image-topic", CAMERA, "--odom-topic", ODOM,
                                    "--instruction", run.plans[0].instruction, "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and "BagImportError" in res.output and match in res.output, res.output
    assert "Traceback" not in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def test_a_phase_topic_with_names_that_are_no_phase_is_refused(run, tmp_path):
    bag = _rosbag2(run, tmp_path / "bag", edit=lambda ms, ts: [
        (t, k, s, ts.types["std_msgs/msg/String"](data="flying")) if t == PHASE else (t, k, s, m) for t, k, s, m in ms])
    with pytest.raises(BagImportError, match="flying"):
        import_bag(bag, tmp_path / "out", CAMERA, ODOM, decompose(run.plans[0].instruction), phase_topic=PHASE)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def test_a_fast_camera_is_thinned_to_a_frame_about_each_metre_with_the_last_kept():
    travel = np.arange(0.0, 50.0, 0.15)  # a 10 Hz camera at 1.5 m/s
    kept = frame_picks(travel)
    gaps = np.diff(travel[kept])
    assert kept[0] == 0 and kept[-1] == len(travel) - 1, "the first image and the run's last"
    assert np.all((gaps[:-1] > 0.9) & (gaps[:-1] < 1.1)), "each the image nearest a metre on"
    assert abs(len(kept) - 50) <= 2


@pytest.mark.parametrize("travel, kept", [
    ([0.0, 0.93, 2.0, 3.08, 4.0, 4.2], [0, 1, 2, 3, 4, 5]),  # about a metre apart, then a rest frame: all kept
    ([0.0, 0.93, 2.0, 3.08, 3.9, 4.0], [0, 1, 2, 3, 5]),  # of two, the one nearer a metre on
    ([0.0, 1.0, 2.0, 6.0, 7.0], [0, 1, 2, 3, 4]),  # a gap in the images: the first beyond it, then on from there
    ([0.0, 0.0, 0.0, 1.0, 1.0, 1.0], [0, 3, 5]),  # at rest: one image of each stop, and the last
    ([0.0, 0.2, 0.4], [0, 2]),  # less than a metre in all: the first and the last
    ([0.0], [0]),
])
def test_frame_picks_keep_frames_that_are_already_a_metre_apart(travel, kept):
    assert frame_picks(np.asarray(travel)) == kept


def test_a_run_that_hardly_moves_is_refused(run, tmp_path):
    def still(messages, ts):  # every odometry message at the first one's place: the vessel never moves
        import dataclasses

        first = next(m for m in messages if m[0] == ODOM)[3].pose
        return [(t, k, s, dataclasses.replace(m, pose=first)) if t == ODOM else (t, k, s, m)
                for t, k, s, m in messages]

    bag = _rosbag2(run, tmp_path / "bag", edit=still)
    with pytest.raises(BagImportError, match="a route needs two a metre apart"):
        import_bag(bag, tmp_path / "out", CAMERA, ODOM, decompose(run.plans[0].instruction))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def test_a_linked_partial_folder_is_refused_and_nothing_is_deleted_through_it(run, tmp_path):
    from rivervln.utils.folder_lock import PARTIAL_MARK

    bag = _rosbag2(run, tmp_path / "run_bag")
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / PARTIAL_MARK).write_text("1 import-bag\n")
    (outside / "a.txt").write_text("keep me")
    (tmp_path / "imported.partial").symlink_to(outside, target_is_directory=True)
    res = CliRunner().invoke(main, ["import-bag", str(bag), "--image-topic", CAMERA, "--odom-topic", ODOM,
                                    "--instruction", run.plans[0].instruction, "--out", str(tmp_path / "imported")])
    assert res.exit_code == 1 and "Error: ConfigError:" in res.output and "link" in res.output, res.output
    assert sorted(p.name for p in outside.iterdir()) == [PARTIAL_MARK, "a.txt"]
    assert not (tmp_path / "imported").exists() and not (tmp_path / "imported").is_symlink()
