"""Reading a recorded run for ``rivervln import-bag``: two passes over the bag, each bounded by its size.

The first pass (:func:`scan_bag`) reads the odometry and the phases and only the stamps of the images;
the odometry is checked against what a surface vessel can do (:func:`check_motion`). The importer then
picks its frames from the images' stamps, and the second pass (:func:`picked_images`) decodes only
those, one at a time, for the importer to write as each comes: memory follows one frame, not the
images the bag holds (decoding every image before the pick would hold them all: some 1.6 GB for a
2.8 MB bag of 3,000 tiny images). An image is refused by its header, before it is decoded, when it has
more than ``MAX_IMAGE_PIXELS``. Anything the bag's reader raises on a bag that is truncated, damaged or of no
known kind (rosbags' reader errors, a decompressor's, a message that does not deserialize) is a
:class:`BagImportError` naming the bag.

Odometry no surface vessel produces is refused, each message as it is in the bag
(:func:`check_fields`), then the run (rows t, x, y, yaw, u, v, r: :func:`check_motion`):
- a value that is not finite in any numeric field (position, orientation, twist, either covariance:
  those the importer does not use too), a position z over ``MAX_ALTITUDE``, an orientation that is no
  unit quaternion (its norm more than ``QUATERNION_TOLERANCE`` from 1: all zeros, an unset pose, was
  read as yaw 0, and one of 1e300 overflowed the yaw's arithmetic);
- a position over ``MAX_POSITION`` from its frame's origin, a twist over ``MAX_SPEED`` (u, v) or
  ``MAX_YAW_RATE`` (r);
- a step faster than ``MAX_SPEED`` between two messages (a position glitch; over at least
  ``MIN_STEP_S``), and more than ``MAX_SPEED`` x ``SPEED_WINDOW`` of travel within any
  ``SPEED_WINDOW``: a burst of messages 1 ns apart, or at one stamp, that teleports a step at a time;
- a heading the poses turn faster than ``MAX_YAW_RATE`` between two messages (over at least
  ``SPEED_WINDOW``: messages logged together are judged over the window), and more than
  ``MAX_YAW_RATE`` x ``SPEED_WINDOW`` of turning within any ``SPEED_WINDOW`` (a heading that flips by
  pi every 50 ms implied 63 rad/s, its twist saying 0);
- a gap over ``MAX_GAP`` between two messages (a clock jump).
"""

from __future__ import annotations

import contextlib
import io
import os
import stat
from pathlib import Path

import numpy as np

from rivervln.data.format import IMAGE_SIZE, MAX_IMAGE_PIXELS, DatasetFormatError
from rivervln.errors import RiverVLNError
from rivervln.geometry import wrap_angle
from rivervln.tasks.plan import PHASES
from rivervln.utils.bounded_read import MAX_JSON_BYTES, file_kind

MAX_SPEED = 30.0  # m/s: faster than any surface vessel, so a glitch (over a step, or over a window)
SPEED_WINDOW = 0.1  # s: speed is judged over at least this much time, so a burst of tiny steps adds up
MIN_STEP_S = 1e-3  # s: one step's speed is judged over at least this (two messages at one stamp)
MAX_GAP = 10.0  # s between two odometry messages: longer is a clock jump or a paused recording
MAX_YAW_RATE = 2 * np.pi  # rad/s: a full turn a second, beyond any surface vessel
MAX_POSITION = 1e7  # m from the odometry frame's origin (x, y): any Earth-fixed frame (UTM) is within it
MAX_ALTITUDE = 1e4  # m, |z|: above any water on Earth (an altitude in a UTM frame passes; ECEF's z, ~1e6, does not)
QUATERNION_TOLERANCE = 1e-2  # |norm - 1| an orientation may have: float32 rounding and an estimator's drift
ODOMETRY_FIELDS = tuple(f"pose.pose.{a}" for a in ("position.x", "position.y", "position.z", "orientation.x",
                                                   "orientation.y", "orientation.z", "orientation.w")) + tuple(
    f"twist.twist.{a}.{c}" for a in ("linear", "angular") for c in "xyz")
MIN_IMAGE = (16, 9)  # px: a 16:9 frame needs at least this


class BagImportError(DatasetFormatError):
    """The bag cannot be read, lacks a topic, has one of another type, or has too little of the run."""


@contextlib.contextmanager
def _reading(bag: Path):
    """Whatever the bag's reader (or a decompressor, or a deserialiser under it) raises, as a
    :class:`BagImportError` naming the bag; rivervln's own errors pass as they are."""
    try:
        yield
    except RiverVLNError:
        raise
    except Exception as exc:  # a foreign file's reader: any of its failures is the bag's
        raise BagImportError(f"{bag}: cannot read it as a ROS 1 or ROS 2 bag or an MCAP file, or it is damaged or "
                             f"truncated ({type(exc).__name__}: {str(exc)[:200]})") from None


def check_bag_files(bag: Path) -> None:
    """Refuse (:class:`BagImportError`) a bag the reader would block on or read without end, before it opens
    anything: the bag, or for a rosbag2 folder its ``metadata.yaml`` and every file in it, must be a
    regular file (a FIFO there blocked the reader, SIGTERM and Ctrl-C too, in sqlite's open; a device is
    read for ever), the metadata at most ``MAX_JSON_BYTES``."""
    try:
        top = os.stat(bag)
    except OSError as exc:
        raise BagImportError(f"{bag}: cannot be read ({exc.strerror or exc})") from None
    if not stat.S_ISDIR(top.st_mode):
        entries = [(bag, top)]
    else:
        try:
            names = sorted(os.listdir(bag))
        except OSError as exc:
            raise BagImportError(f"{bag}: the bag's folder cannot be listed ({exc.strerror or exc})") from None
        entries = []
        for name in names:
            try:
                entries.append((bag / name, os.stat(bag / name)))  # through a link: what the reader would open
            except OSError:
                continue  # a dangling link: the reader names a file it needs and cannot find
    for path, st in entries:
        if not stat.S_ISREG(st.st_mode) and not (path != bag and stat.S_ISDIR(st.st_mode)):
            raise BagImportError(f"{path} is {file_kind(st.st_mode)}, not a regular file; import-bag reads a bag "
                                 "(a .mcap or .bag file, or a rosbag2 folder of metadata.yaml and its .db3 or .mcap "
                                 "files) only from plain files: copy the recording to a file and import that")
        if path.name == "metadata.yaml" and st.st_size > MAX_JSON_BYTES:
            raise BagImportError(f"{path} is {st.st_size:,} bytes, more than the {MAX_JSON_BYTES:,} a bag's metadata "
                                 "takes; it is no rosbag2 metadata file")


def _open(bag: Path):
    check_bag_files(bag)  # before the reader opens anything (it would block on a FIFO)
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise BagImportError("reading bags needs rosbags: pip install 'rivervln[ros]'") from None
    return AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))


def ros2_name(msgtype: str) -> str:
    """``pkg/msg/Type`` for ``pkg/Type`` too (ROS 1 and some MCAP writers name schemas so)."""
    pkg, _, rest = msgtype.partition("/")
    return msgtype if rest.startswith("msg/") else f"{pkg}/msg/{rest}"


def scan_bag(bag: Path, image_topic: str, odom_topic: str, phase_topic: str | None):
    """The first pass: (odometry (N, 7) rows t s, x, y, yaw (unwrapped), u, v, r, checked (every field of
    every message: :func:`check_fields`; the run: :func:`check_motion`); images' times (s, sorted) and
    their ordinals in the bag's image order; phases [(t s, name)]). Times count from the first odometry
    message, in whole nanoseconds."""
    wanted = {odom_topic: ("nav_msgs/msg/Odometry",), image_topic: ("sensor_msgs/msg/CompressedImage",
                                                                  "sensor_msgs/msg/Image")}
    if phase_topic:
        wanted[phase_topic] = ("std_msgs/msg/String",)
    odometry, stamps, phases = [], [], []
    with _reading(bag), _open(bag) as reader:
        found = {c.topic: ros2_name(c.msgtype) for c in reader.connections}
        for topic, kinds in wanted.items():
            if topic not in found:
                raise BagImportError(f"{bag} has no topic {topic}; it has {sorted(found)[:50]}")
            if found[topic] not in kinds:
                raise BagImportError(f"{bag}: {topic} is {found[topic]}, expected {' or '.join(kinds)}")
        conns = [c for c in reader.connections if c.topic in (odom_topic, phase_topic)]
        for conn, stamp, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, ros2_name(conn.msgtype))
            if conn.topic == odom_topic:
                p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
                values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, *(getattr(getattr(tw, a), c) for a in ("linear", "angular")
                                                              for c in "xyz"))  # as ODOMETRY_FIELDS
                odometry.append((int(stamp), tuple(float(v) for v in values), _non_finite_covariance(msg)))
            else:
                phases.append((int(stamp), str(msg.data)))
        stamps = [int(stamp) for _, stamp, _ in reader.messages(connections=_image_connections(reader, image_topic))]
    if len(odometry) < 2 or not stamps:
        raise BagImportError(f"{bag}: too little of the run ({len(odometry)} odometry messages, {len(stamps)} images)")
    odometry.sort(key=lambda m: m[0])
    t0 = odometry[0][0]  # ns: times count from the first odometry message, in whole ns (exact for any clock)
    t = np.array([(ns - t0) / 1e9 for ns, _, _ in odometry], float)
    fields = np.array([values for _, values, _ in odometry], float)
    check_fields(bag, t, fields, [covariance for _, _, covariance in odometry])
    x, y, z, w = fields[:, 3:7].T  # a unit quaternion (checked): its yaw (about z, REP-103)
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y ** 2 + z ** 2))
    odo = np.column_stack([t, fields[:, 0], fields[:, 1], yaw, fields[:, 7], fields[:, 8], fields[:, 12]])
    order = sorted(range(len(stamps)), key=lambda n: stamps[n])  # stable: the bag's order among equal stamps
    image_times = np.array([(stamps[n] - t0) / 1e9 for n in order], float)
    phases = sorted(((ns - t0) / 1e9, name) for ns, name in phases)
    check_motion(bag, odo)
    unknown = sorted({name for _, name in phases} - set(PHASES))
    if unknown:
        raise BagImportError(f"{bag}: {phase_topic} says phase name(s) {[n[:40] for n in unknown[:5]]} that are none "
                             f"of {list(PHASES)}")
    odo[:, 3] = np.unwrap(odo[:, 3])
    return odo, image_times, np.array(order, int), phases


def _non_finite_covariance(msg) -> str | None:
    """The name of the message's first covariance that holds a value that is not finite; None: both finite."""
    for name, cov in (("pose.covariance", msg.pose.covariance), ("twist.covariance", msg.twist.covariance)):
        if not np.isfinite(np.asarray(cov, float)).all():
            return name
    return None


def check_fields(bag: Path, t: np.ndarray, fields: np.ndarray, covariances: list) -> None:
    """Refuse an odometry message no surface vessel's odometry holds (``fields``: rows of
    :data:`ODOMETRY_FIELDS` in time order, at times ``t`` s; ``covariances``: each message's first
    non-finite covariance's name, or None): a value that is not finite, |z| over ``MAX_ALTITUDE``, an
    orientation whose norm is more than ``QUATERNION_TOLERANCE`` from 1."""
    def refuse(k: int, what: str):
        raise BagImportError(f"{bag}: odometry message {k} (t = {t[k]:.2f} s) has {what}")

    bad = ~np.isfinite(fields)
    rows = np.flatnonzero(bad.any(axis=1) | np.array([c is not None for c in covariances]))
    if rows.size:
        k = int(rows[0])
        name = ODOMETRY_FIELDS[int(np.argmax(bad[k]))] if bad[k].any() else covariances[k]
        value = f" ({fields[k, ODOMETRY_FIELDS.index(name)]})" if name in ODOMETRY_FIELDS else ""
        refuse(k, f"a non-finite value in {name}{value}: every number in an odometry message must be finite")
    high = np.abs(fields[:, 2]) > MAX_ALTITUDE
    if high.any():
        k = int(np.flatnonzero(high)[0])
        refuse(k, f"a position z of {fields[k, 2]:.6g} m, over {MAX_ALTITUDE:g} m from its frame's origin: no surface "
                  "vessel's (an Earth-centred frame's z is some 1e6 m: record odometry in a local frame, such as "
                  "map, odom or UTM)")
    q = fields[:, 3:7]
    scale = np.abs(q).max(axis=1)  # the norm without overflow (a quaternion of 1e300 squared is inf)
    with np.errstate(over="ignore"):
        norm = scale * np.sqrt(((q / np.where(scale > 0, scale, 1.0)[:, None]) ** 2).sum(axis=1))
    off = ~(np.abs(norm - 1) <= QUATERNION_TOLERANCE)
    if off.any():
        k = int(np.flatnonzero(off)[0])
        kind = "all zeros: an unset orientation" if norm[k] == 0 else "overflowing" if not np.isfinite(norm[k]) \
            else "damaged, or never normalised"
        refuse(k, f"an orientation quaternion (x, y, z, w) = ({', '.join(f'{v:.6g}' for v in q[k])}) of norm "
                  f"{norm[k]:.6g}, not a unit quaternion ({kind}; its norm must be within {QUATERNION_TOLERANCE:g} "
                  "of 1): no heading can be read from it")


def _image_connections(reader, image_topic: str) -> list:
    return [c for c in reader.connections if c.topic == image_topic]


def picked_images(bag: Path, image_topic: str, picks: dict[int, int]):
    """The second pass: ``(k, (288, 512, 3) uint8 RGB)`` for each image whose ordinal (in the bag's image
    order, as :func:`scan_bag` counted it) ``picks`` maps to frame ``k``, decoded one at a time."""
    done = 0
    with _reading(bag), _open(bag) as reader:
        for n, (conn, _, raw) in enumerate(reader.messages(connections=_image_connections(reader, image_topic))):
            if n in picks:
                kind = ros2_name(conn.msgtype)
                yield picks[n], decode_image(reader.deserialize(raw, kind), kind)
                done += 1
    if done != len(picks):
        raise BagImportError(f"{bag}: {done} of the {len(picks)} images picked could be read again; was the bag "
                             "changed while it was imported?")


def check_motion(bag: Path, odo: np.ndarray) -> None:
    """Refuse odometry no surface vessel produces (rows t, x, y, yaw, u, v, r; sorted by t)."""
    bad = ~np.isfinite(odo).all(axis=1)
    if bad.any():
        raise BagImportError(f"{bag}: odometry message {int(np.flatnonzero(bad)[0])} has a non-finite value")
    for cols, limit, what in (((1, 2), MAX_POSITION, "a position over {:g} m from its frame's origin"),
                              ((4, 5), MAX_SPEED, "a twist (linear x or y) over {:g} m/s"),
                              ((6,), MAX_YAW_RATE, "a twist (yaw rate) over {:.3g} rad/s")):
        over = (np.abs(odo[:, cols]) > limit).any(axis=1)
        if over.any():
            k = int(np.flatnonzero(over)[0])
            raise BagImportError(f"{bag}: odometry message {k} (t = {odo[k, 0]:.2f} s) has {what.format(limit)} "
                                 f"({', '.join(f'{v:.6g}' for v in odo[k, 1:])}): no surface vessel's")
    t = odo[:, 0]
    dt = np.diff(t)
    if (dt > MAX_GAP).any():
        k = int(np.argmax(dt))
        raise BagImportError(f"{bag}: the odometry has a gap of {dt[k]:.6g} s after t = {t[k]:.2f} s (more than "
                             f"{MAX_GAP:g} s: a clock jump or a paused recording); import the run in parts")
    step = np.hypot(*np.diff(odo[:, 1:3], axis=0).T)
    fast = step > MAX_SPEED * np.maximum(dt, MIN_STEP_S)
    if fast.any():
        k = int(np.flatnonzero(fast)[0])
        raise BagImportError(f"{bag}: the odometry jumps {step[k]:.6g} m in {dt[k]:.3g} s at t = {t[k]:.2f} s "
                             f"(faster than {MAX_SPEED:g} m/s: a position glitch)")
    last = np.searchsorted(t, t + SPEED_WINDOW, side="right") - 1  # the last message within the window from each
    moved = _within_window(step, last)
    burst = moved > MAX_SPEED * SPEED_WINDOW * (1 + 1e-9)
    if burst.any():
        k = int(np.flatnonzero(burst)[0])
        raise BagImportError(f"{bag}: the odometry travels {moved[k]:.6g} m within {SPEED_WINDOW:g} s from t = "
                             f"{t[k]:.2f} s, over {last[k] - k} messages (faster than {MAX_SPEED:g} m/s: a position "
                             "glitch, a burst of steps each too small to see)")
    _check_turning(bag, t, dt, odo[:, 3], last)


def _check_turning(bag: Path, t: np.ndarray, dt: np.ndarray, yaw: np.ndarray, last: np.ndarray) -> None:
    """Refuse a heading the poses turn faster than ``MAX_YAW_RATE``: between two messages (judged over at
    least ``SPEED_WINDOW``, as log times cluster), and in all within any ``SPEED_WINDOW`` (``last``: the
    last message within the window from each)."""
    turn = np.abs(wrap_angle(np.diff(yaw)))  # each step's turn, the short way round
    fast = turn > MAX_YAW_RATE * np.maximum(dt, SPEED_WINDOW) * (1 + 1e-9)
    if fast.any():
        k = int(np.flatnonzero(fast)[0])
        raise BagImportError(f"{bag}: the odometry's heading turns {turn[k]:.6g} rad in {dt[k]:.3g} s at t = "
                             f"{t[k]:.2f} s (faster than {MAX_YAW_RATE:.3g} rad/s over {SPEED_WINDOW:g} s or more: a "
                             "heading glitch, or orientations that are not the vessel's)")
    spun = _within_window(turn, last)
    burst = spun > MAX_YAW_RATE * SPEED_WINDOW * (1 + 1e-9)
    if burst.any():
        k = int(np.flatnonzero(burst)[0])
        raise BagImportError(f"{bag}: the odometry's heading turns {spun[k]:.6g} rad within {SPEED_WINDOW:g} s from "
                             f"t = {t[k]:.2f} s, over {last[k] - k} messages (faster than {MAX_YAW_RATE:.3g} rad/s: a "
                             "heading glitch, or a burst of turns each too small to see)")


def _within_window(steps: np.ndarray, last: np.ndarray) -> np.ndarray:
    """For each message, the sum of ``steps`` (one between each two messages) from it to ``last[k]``."""
    total = np.concatenate([[0.0], np.cumsum(steps)])
    return total[last] - total


def decode_image(msg, msgtype: str) -> np.ndarray:
    """The message's picture as RGB, centre-cropped to 16:9 and resized to the network's size; one of more
    than ``MAX_IMAGE_PIXELS`` is refused by its header, before it is decoded."""
    from PIL import Image

    if msgtype.endswith("CompressedImage"):
        try:
            img = Image.open(io.BytesIO(bytes(msg.data)))  # reads the header only
        except (OSError, ValueError, Image.DecompressionBombError) as exc:
            raise BagImportError(f"a compressed image does not decode ({type(exc).__name__}: {exc})") from None
        _check_size(*img.size)
        try:
            img = img.convert("RGB")
        except (OSError, ValueError, Image.DecompressionBombError) as exc:
            raise BagImportError(f"a compressed image does not decode ({type(exc).__name__}: {exc})") from None
    else:
        channels = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}
        if msg.encoding not in channels:
            raise BagImportError(f"image encoding {str(msg.encoding)[:40]!r} is not one of {sorted(channels)}")
        c = channels[msg.encoding]
        h, w, step = int(msg.height), int(msg.width), int(msg.step)
        if h < 1 or w < 1 or step < w * c or len(msg.data) != h * step:
            raise BagImportError(f"a raw image of {w}x{h} ({msg.encoding}, step {step}) has {len(msg.data)} "
                                 f"bytes; it needs height x step = {h * step} with step >= {w * c}")
        _check_size(w, h)
        a = np.frombuffer(bytes(msg.data), np.uint8).reshape(h, step)[:, :w * c]
        a = a.reshape(h, w, c)
        a = a[..., [2, 1, 0]] if msg.encoding.startswith("bgr") else a[..., :3] if c > 1 else np.repeat(a, 3, -1)
        img = Image.fromarray(np.ascontiguousarray(a))
    w, h = img.size
    if w < MIN_IMAGE[0] or h < MIN_IMAGE[1]:
        raise BagImportError(f"an image of {w}x{h} pixels is too small for a 16:9 frame")
    tw, th = IMAGE_SIZE
    cw, ch = (w, round(w * th / tw)) if w * th <= h * tw else (round(h * tw / th), h)
    left, top = (w - cw) // 2, (h - ch) // 2
    return np.asarray(img.crop((left, top, left + cw, top + ch)).resize((tw, th), Image.BILINEAR))


def _check_size(w: int, h: int) -> None:
    if w * h > MAX_IMAGE_PIXELS:
        raise BagImportError(f"an image of {w}x{h} has {w * h:,} pixels; import-bag takes images of at most "
                             f"{MAX_IMAGE_PIXELS:,} pixels: republish the camera at a smaller size")
