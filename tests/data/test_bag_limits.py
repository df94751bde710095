"""import-bag's bounds (issue 34): odometry no vessel makes at any time scale, twist and positions out of
range, orientations that are no unit quaternion, headings that turn faster than any vessel, non-finite
fields the importer does not use, images too large to decode, bags that are damaged, and memory that
follows the frames kept, not the images the bag holds. The bags are written by test_bag_import's helpers."""

import dataclasses
import io
import struct
import tracemalloc
import zlib

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image
from test_bag_import import CAMERA, ODOM, _bare_mcap, _rosbag2

from rivervln.cli import main
from rivervln.data import RiverVLNDataset
from rivervln.data.bag_import import BagImportError, import_bag
from rivervln.language import decompose


@pytest.fixture(scope="module")
def run(tiny):
    return RiverVLNDataset(tiny).episodes("val")[0]


def _with_pose(msg, dx: float):
    pose = msg.pose.pose
    point = dataclasses.replace(pose.position, x=pose.position.x + dx)
    return dataclasses.replace(msg, pose=dataclasses.replace(msg.pose, pose=dataclasses.replace(pose, position=point)))


def _excursion(step: float, n: int, dt: float):
    """After odometry message 30, ``n`` messages ``dt`` s apart (0: all at its stamp) each ``step`` m further
    in x, then back again: a teleport out and back that each single step hides (2.9 cm in 1 ns or less)."""
    def edit(messages, ts):
        topic, kind, t, msg = messages[[i for i, m in enumerate(messages) if m[0] == ODOM][30]]
        ks = list(range(1, n + 1)) + list(range(n - 1, 0, -1))
        return messages + [(topic, kind, t + (j + 1) * dt, _with_pose(msg, step * k)) for j, k in enumerate(ks)]
    return edit


def _odometry(k: int | None, change):
    """An edit applying ``change(msg)`` to odometry message ``k`` (None: to every one)."""
    def edit(messages, ts):
        odom = [i for i, m in enumerate(messages) if m[0] == ODOM]
        for i in odom if k is None else [odom[k]]:
            topic, kind, t, msg = messages[i]
            messages[i] = (topic, kind, t, change(msg))
        return messages
    return edit


def _twist(linear_x=None, angular_z=None):
    def change(msg):
        tw = msg.twist.twist
        linear = tw.linear if linear_x is None else dataclasses.replace(tw.linear, x=linear_x)
        angular = tw.angular if angular_z is None else dataclasses.replace(tw.angular, z=angular_z)
        return dataclasses.replace(msg, twist=dataclasses.replace(
            msg.twist, twist=dataclasses.replace(tw, linear=linear, angular=angular)))
    return change


def _replaced(obj, path: str, value):
    """``obj`` (a rosbags message) with the field at dotted ``path`` set to ``value``."""
    head, _, rest = path.partition(".")
    return dataclasses.replace(obj, **{head: _replaced(getattr(obj, head), rest, value) if rest else value})


def _field(path: str, value, k: int | None = None):
    """An edit setting ``path`` (``"pose.pose.position.z"``, ``"twist.twist.angular.x"``, ...) to ``value``
    in odometry message ``k`` (None: every one); ``value`` may be a function of the message's index."""
    def edit(messages, ts):
        odom = [i for i, m in enumerate(messages) if m[0] == ODOM]
        for n, i in enumerate(odom):
            if k is None or n == k:
                topic, kind, t, msg = messages[i]
                messages[i] = (topic, kind, t, _replaced(msg, path, value(n) if callable(value) else value))
        return messages
    return edit


def _orientation(x, y, z, w, k: int | None = None):
    """An edit setting the orientation (x, y, z, w) of odometry message ``k`` (None: every one)."""
    edits = [_field(f"pose.pose.orientation.{c}", v, k) for c, v in zip("xyzw", (x, y, z, w), strict=True)]

    def edit(messages, ts):
        for one in edits:
            messages = one(messages, ts)
        return messages
    return edit


def _rounded_orientation(scale: float = 1.0, k: int | None = None, float32: bool = False):
    """An edit scaling the orientation quaternion of odometry message ``k`` (None: every one) by ``scale``,
    or rounding it to float32."""
    def edit(messages, ts):
        odom = [i for i, m in enumerate(messages) if m[0] == ODOM]
        for i in odom if k is None else [odom[k]]:
            topic, kind, t, msg = messages[i]
            q = msg.pose.pose.orientation
            values = {c: float(np.float32(getattr(q, c)) if float32 else getattr(q, c) * scale) for c in "xyzw"}
            messages[i] = (topic, kind, t, _replaced(msg, "pose.pose.orientation", dataclasses.replace(q, **values)))
        return messages
    return edit


def _spin(turn: float, n: int, dt: float):
    """After odometry message 30, ``n`` messages ``dt`` s apart each ``turn`` rad further round, then back
    again, at its place: a spin out and back that each single step hides (6 mrad in 1 ns)."""
    def edit(messages, ts):
        topic, kind, t, msg = messages[[i for i, m in enumerate(messages) if m[0] == ODOM][30]]
        q = msg.pose.pose.orientation
        yaw = 2 * np.arctan2(q.z, q.w)
        ks = list(range(1, n + 1)) + list(range(n - 1, 0, -1))
        turned = [dataclasses.replace(q, z=float(np.sin((yaw + turn * k) / 2)), w=float(np.cos((yaw + turn * k) / 2)))
                  for k in ks]
        return messages + [(topic, kind, t + (j + 1) * dt, _replaced(msg, "pose.pose.orientation", o))
                           for j, o in enumerate(turned)]
    return edit


@pytest.mark.parametrize("name, edit, match", [
    ("an all-zero quaternion", _orientation(0.0, 0.0, 0.0, 0.0),
     r"odometry message 0 \(t = 0.00 s\) has an orientation quaternion .* of norm 0, not a unit quaternion \(all"),
    ("a quaternion of 1e300", _orientation(0.0, 0.0, 1e300, 1e300),
     r"odometry message 0 .* of norm 1.41421e\+300, not a unit quaternion"),
    ("one quaternion of norm 1.05", _rounded_orientation(1.05, k=17),
     r"odometry message 17 \(t = 0.85 s\) has an orientation quaternion .* of norm 1.05, not a unit quaternion"),
    ("a NaN quaternion", _field("pose.pose.orientation.w", float("nan"), k=20),
     r"odometry message 20 \(t = 1.00 s\) has a non-finite value in pose.pose.orientation.w"),
    ("a heading flipping by pi every 50 ms", _orientation(0.0, 0.0, lambda i: float(i % 2), lambda i: float(1 - i % 2)),
     r"heading turns 3.14159 rad in 0.05 s at t = 0.00 s \(faster than 6.28 rad/s"),
    ("a heading turning 6 mrad and back per message 1 ns apart", _spin(0.006, 150, 1e-9),
     r"heading turns [\d.]+ rad within 0.1 s from t = 1\.[45]0 s, over \d+ messages"),
    ("position z NaN", _field("pose.pose.position.z", float("nan"), k=10),
     r"odometry message 10 \(t = 0.50 s\) has a non-finite value in pose.pose.position.z \(nan\)"),
    ("position z 5e6 m (an Earth-centred frame)", _field("pose.pose.position.z", 5e6),
     r"odometry message 0 .* a position z of 5e\+06 m, over 10000 m"),
    ("twist linear z inf", _field("twist.twist.linear.z", float("inf"), k=10),
     r"odometry message 10 .* non-finite value in twist.twist.linear.z \(inf\)"),
    ("twist angular x NaN", _field("twist.twist.angular.x", float("nan"), k=3), r"twist.twist.angular.x \(nan\)"),
    ("twist angular y -inf", _field("twist.twist.angular.y", -float("inf"), k=3), r"twist.twist.angular.y \(-inf\)"),
    ("a NaN in the pose's covariance", _field("pose.covariance", np.full(36, np.nan), k=5),
     r"odometry message 5 .* non-finite value in pose.covariance"),
])
def test_odometry_fields_and_headings_no_vessel_has_are_named_by_message(run, tmp_path, name, edit, match):
    bag = _rosbag2(run, tmp_path / "bag", edit=edit)
    res = CliRunner().invoke(main, ["import-bag", str(bag), "--image-topic", CAMERA, "--odom-topic", ODOM,
                                    "--instruction", run.plans[0].instruction, "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and "Error: BagImportError:" in res.output, res.output
    assert "damaged or truncated" not in res.output, "the cause, not the reader's failure"
    with pytest.raises(BagImportError, match=match):
        import_bag(bag, tmp_path / "out", CAMERA, ODOM, decompose(run.plans[0].instruction))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


@pytest.mark.parametrize("name, edit", [
    ("a quaternion of norm 1.009", _rounded_orientation(1.009, k=17)),
    ("every quaternion of norm 0.995", _rounded_orientation(0.995)),
    ("float32-rounded quaternions", _rounded_orientation(float32=True)),
    ("position z of 3,812 m (Lake Titicaca in a UTM frame)", _field("pose.pose.position.z", 3812.0)),
])
def test_odometry_within_the_bounds_imports_as_before(run, tmp_path, name, edit):
    plain = import_bag(_rosbag2(run, tmp_path / "plain_bag"), tmp_path / "plain", CAMERA, ODOM,
                       decompose(run.plans[0].instruction))
    summary = import_bag(_rosbag2(run, tmp_path / "bag", edit=edit), tmp_path / "out", CAMERA, ODOM,
                         decompose(run.plans[0].instruction))
    assert summary["frames"] == plain["frames"] and summary["length_m"] == pytest.approx(plain["length_m"])
    yaw = np.asarray(RiverVLNDataset(tmp_path / "out").episodes("test-unseen")[0].frames["yaw"])
    before = np.asarray(RiverVLNDataset(tmp_path / "plain").episodes("test-unseen")[0].frames["yaw"])
    assert np.abs(yaw - before).max() < 0.02


@pytest.mark.parametrize("name, edit, match", [
    ("a burst 1 ns apart", _excursion(0.029, 1000, 1e-9), "position glitch"),
    ("a teleport at one stamp", _excursion(0.029, 200, 0.0), "position glitch"),
    ("forward speed 1e300", _odometry(12, _twist(linear_x=1e300)), "twist"),
    ("forward speed 40 m/s", _odometry(12, _twist(linear_x=40.0)), "twist"),
    ("yaw rate 1e300", _odometry(12, _twist(angular_z=-1e300)), "twist"),
    ("a run 1e8 m from its frame's origin", _odometry(None, lambda m: _with_pose(m, 1e8)), "position"),
])
def test_odometry_no_vessel_makes_at_any_time_scale_is_refused(run, tmp_path, name, edit, match):
    bag = _rosbag2(run, tmp_path / "bag", edit=edit)
    with pytest.raises(BagImportError, match=match):
        import_bag(bag, tmp_path / "out", CAMERA, ODOM, decompose(run.plans[0].instruction))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def _png(w: int, h: int, pixels: tuple[int, int] | None = None) -> bytes:
    """A greyscale PNG of ``w`` x ``h`` (one zlib stream of zero rows, compressed as it is made); with
    ``pixels`` (width, height), a header that claims ``w`` x ``h`` over the rows of an image of that size."""
    z = zlib.compressobj(9)
    pw, ph = pixels or (w, h)
    row = b"\x00" * (pw + 1)
    rows = [z.compress(row) for _ in range(ph)] + [z.flush()]

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", b"".join(rows)) + chunk(b"IEND", b""))


def _compressed(k: int | None, data: bytes):
    """An edit making image ``k`` (None: every image) the compressed ``data``."""
    def edit(messages, ts):
        cams = [i for i, m in enumerate(messages) if m[0] == CAMERA]
        for i in cams if k is None else [cams[k]]:
            topic, kind, t, msg = messages[i]
            messages[i] = (topic, kind, t, ts.types["sensor_msgs/msg/CompressedImage"](
                header=msg.header, format="png", data=np.frombuffer(data, np.uint8)))
        return messages
    return edit


@pytest.mark.parametrize("data", [_png(4100, 4100), _png(12000, 6750, pixels=(16, 9))],
                         ids=["4100x4100 px", "12000x6750 px, header only"])
def test_an_image_over_the_pixel_limit_is_refused_before_it_is_decoded(run, tmp_path, data):
    bag = _rosbag2(run, tmp_path / "bag", edit=_compressed(2, data))
    res = CliRunner().invoke(main, ["import-bag", str(bag), "--image-topic", CAMERA, "--odom-topic", ODOM,
                                    "--instruction", run.plans[0].instruction, "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and "Error: BagImportError:" in res.output, res.output
    assert "pixels" in res.output and "at most" in res.output, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def test_memory_follows_the_frames_kept_not_the_images_in_the_bag(run, tmp_path):
    """600 tiny images over the route (a few cm apart): about one per metre is kept, only those are decoded,
    and each is written as it is decoded (every image decoded first held 600 frames of 512x288: 265 MB)."""
    def many(messages, ts):
        cams = [m for m in messages if m[0] == CAMERA]
        t0, t1, header = cams[0][2], cams[-1][2], cams[0][3].header
        data = np.frombuffer(_png(16, 9), np.uint8)
        return [m for m in messages if m[0] != CAMERA] + [
            (CAMERA, "sensor_msgs/msg/CompressedImage", t0 + (t1 - t0) * k / 599,
             ts.types["sensor_msgs/msg/CompressedImage"](header=header, format="png", data=data)) for k in range(600)]

    bag = _rosbag2(run, tmp_path / "bag", edit=many)
    tracemalloc.start()
    try:
        summary = import_bag(bag, tmp_path / "out", CAMERA, ODOM, decompose(run.plans[0].instruction))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 40e6, f"{peak / 1e6:.0f} MB traced for {summary['frames']} frames"
    assert summary["length_m"] / 1.5 < summary["frames"] < 400, "about a frame per metre, of 600 images"


@pytest.fixture(scope="module")
def good_mcap(run, tmp_path_factory):
    return _bare_mcap(run, tmp_path_factory.mktemp("mcap") / "run.mcap").read_bytes()


def _flipped(data: bytes, at: float) -> bytes:
    b = bytearray(data)
    b[int(len(b) * at)] ^= 0xFF
    return bytes(b)


@pytest.mark.parametrize("name, damage", [
    ("truncated to half", lambda d: d[: len(d) // 2]),
    ("truncated by 100 bytes", lambda d: d[:-100]),
    ("a flipped byte at 30%", lambda d: _flipped(d, 0.3)),
    ("a flipped byte at 60%", lambda d: _flipped(d, 0.6)),
    ("a flipped byte at 5%", lambda d: _flipped(d, 0.05)),
])
def test_a_damaged_mcap_is_a_bag_import_error_and_leaves_nothing(good_mcap, run, tmp_path, name, damage):
    bag = tmp_path / "run.mcap"
    bag.write_bytes(damage(good_mcap))
    res = CliRunner().invoke(main, ["import-bag", str(bag), "--image-topic", CAMERA, "--odom-topic", ODOM,
                                    "--instruction", run.plans[0].instruction, "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and "Error: BagImportError:" in res.output, res.output
    assert isinstance(res.exception, SystemExit), "a named error, not a traceback"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


def test_picked_images_that_are_raw_and_oversized_are_refused(run, tmp_path, monkeypatch):
    """The pixel limit holds for raw images too (the bag's 640x360 frames, against a limit set below them)."""
    from rivervln.data import bag_reader

    monkeypatch.setattr(bag_reader, "MAX_IMAGE_PIXELS", 640 * 360 - 1)
    bag = _rosbag2(run, tmp_path / "bag", raw_images=True)
    with pytest.raises(BagImportError, match=r"640x360 .*pixels"):
        import_bag(bag, tmp_path / "out", CAMERA, ODOM, decompose(run.plans[0].instruction))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def test_png_helper_makes_real_images():
    assert Image.open(io.BytesIO(_png(40, 30))).convert("RGB").size == (40, 30)
