"""import-bag's bounds (issue 34): odometry no vessel makes at any time scale, twist and positions out of
range, images too large to decode, bags that are damaged, and memory that follows the frames kept, not
the images the bag holds. The bags are written by test_bag_import's helpers."""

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
