"""``rivervln export-mcap``: a dataset route or a closed-loop episode as a ROS 2 bag (MCAP storage).

The bag is written with ``rosbags`` (its ROS 2 Humble type store gives the standard message
definitions and the CDR encoding) as a rosbag2 folder: ``metadata.yaml`` and one ``.mcap`` file,
which ``ros2 bag play`` replays and Foxglove or RViz open. Frames: ``map`` is the world (x east-ish,
y north-ish, as the world's coordinates), ``base_link`` the vessel (REP-103: x forward, y left, z up),
``camera`` its forward camera. Stamps are the run's time (s from its start).

Topics: ``/camera/image/compressed`` (sensor_msgs/CompressedImage, the JPEG frames),
``/odom`` (nav_msgs/Odometry, body-frame twist) and ``/tf`` (map -> base_link), ``/path/reference``
(the expert's path), ``/path/executed`` (the track so far, once a second), ``/path/predicted``
(W1..W6 of each decision, episodes only), ``/instruction`` and ``/phase`` (std_msgs/String: the
agent's online phase, or the oracle's for a dataset route or an agent without one; ``/phase/true``
the oracle's), ``/camera/grounding`` (visualization_msgs/ImageMarker: the grounded or active target's
box in pixels, removed while there is none).

An episode's frames are rendered again at its observations' poses with its trial's appearance (the
renderer is deterministic, so they are the frames the agent saw up to the record's pose rounding,
0.1 mm and 1e-4 rad: a mean difference of about 0.05 grey levels).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from rivervln.closed_loop.episodes import Scenario
from rivervln.closed_loop.record import EpisodeRecord, RecordFormatError
from rivervln.closed_loop.runner import appearance_seed
from rivervln.data.format import jpeg_bytes
from rivervln.errors import RiverVLNError
from rivervln.geometry import polyline_headings, yaw_quaternion
from rivervln.utils.folder_lock import build_then_rename

TOPICS = {
    "/camera/image/compressed": "sensor_msgs/msg/CompressedImage", "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage", "/path/reference": "nav_msgs/msg/Path", "/path/executed": "nav_msgs/msg/Path",
    "/path/predicted": "nav_msgs/msg/Path", "/instruction": "std_msgs/msg/String", "/phase": "std_msgs/msg/String",
    "/phase/true": "std_msgs/msg/String", "/camera/grounding": "visualization_msgs/msg/ImageMarker",
}
MAP, BASE, CAMERA = "map", "base_link", "camera"
PATH_EVERY = 5  # odometry samples per pose of /path/executed (0.5 s of an episode's 10 Hz track)


class ExportError(RiverVLNError, ValueError):
    """What to export is not a dataset route or an episode record, or the output cannot be written."""


class RunLog:
    """A run as timed samples, the one input of the bag writer: ``odometry`` (N, 7) rows (t s, x m, y m,
    yaw rad, u m/s, v m/s, r rad/s), ``frames`` [(t, jpeg bytes, phase, true phase, box px | None)],
    ``decisions`` [(t, (6, 2) world waypoints)], the reference path (M, 2) and the instruction."""

    def __init__(self, instruction: str, odometry: np.ndarray, reference: np.ndarray, frames: Iterator,
                 decisions: list, image_size: tuple[int, int]):
        odometry, reference = np.asarray(odometry, float), np.asarray(reference, float)
        for name, values in (("odometry", odometry), ("reference path", reference)):
            if values.size and not np.isfinite(values).all():
                row = int(np.flatnonzero(~np.isfinite(values).all(axis=-1))[0]) if values.ndim == 2 else 0
                raise ExportError(f"the run's {name} holds NaN or infinite values (first at row {row}); a bag of "
                                  "it would place the vessel nowhere. Rebuild or re-run the episode")
        for i, (t, waypoints) in enumerate(decisions):
            if not (math.isfinite(t) and np.isfinite(waypoints).all()):
                raise ExportError(f"the run's decision {i} holds NaN or infinite values (its time or waypoints); "
                                  "re-run the episode")
        self.instruction, self.odometry, self.reference = instruction, odometry, reference
        self.frames, self.decisions, self.image_size = frames, decisions, image_size


def episode_log(record: EpisodeRecord, renderer) -> RunLog:
    """The run of a closed-loop episode record, its frames rendered again at its observations."""
    scenario = Scenario(record.spec)
    renderer.load_world(scenario.world)
    renderer.randomize(appearance_seed(record.spec))
    w, h = renderer.camera.width, renderer.camera.height
    traj = record.trajectory
    odometry = np.column_stack([traj[:, 6], traj[:, :6]])

    def frames():
        for o in record.observations:
            box = None if o.grounded_box is None else np.asarray(o.grounded_box) * [w, h, w, h]
            yield o.t, jpeg_bytes(renderer.render(np.asarray(o.pose)).rgb), o.phase or o.true_phase, o.true_phase, box

    decisions = [(d["t"], np.asarray(d["waypoints"], float)[:, :2]) for d in record.decisions]
    return RunLog(record.instruction, odometry, record.reference_path, frames(), decisions, (w, h))


def route_log(episode, instruction: int = 0) -> RunLog:
    """The run of a dataset route (a loader ``Episode``): its frames as stored, the oracle's phases and
    the active target's box, with the expert's 20 Hz trajectory."""
    plans = episode.plans
    if not 0 <= instruction < len(plans):
        raise ExportError(f"route {episode.route_id} has instructions 0..{len(plans) - 1}; got {instruction}")
    f = episode.frames
    states = episode.expert_states  # x, y, yaw, u, v, r at 20 Hz
    odometry = np.column_stack([np.arange(len(states)) / 20.0, states])
    from PIL import Image

    def frames():
        for k in range(episode.n_frames):
            data = episode.image_path(k).read_bytes()
            active = [b for b in episode.boxes(k) if b.get("active")]
            box = np.asarray(active[0]["box"], float) if active else None
            yield float(f["t"][k]), data, str(f["phase"][k]), str(f["phase"][k]), box

    with Image.open(episode.image_path(0)) as im:
        size = im.size
    return RunLog(plans[instruction].instruction, odometry, episode.reference_path, frames(), [], size)


def write_bag(log: RunLog, out: str | Path) -> Path:
    """Write ``log`` as a rosbag2 folder ``out`` (MCAP storage); returns the .mcap file. ``out`` must not
    exist (rosbag2 refuses to write into a bag). The bag is written under ``out.partial`` by one writer
    and renamed to ``out`` only when whole, so a failed or killed export leaves no ``out`` (and a re-run
    clears what it left)."""
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ExportError("writing ROS 2 bags needs rosbags: pip install 'rivervln[ros]'") from None

    out = Path(out)
    if out.exists():
        raise ExportError(f"{out} exists; a bag is written into a new folder")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with build_then_rename(out, "export-mcap") as work:
        bag = work / out.name  # rosbag2 writes only into a folder of its own, named as the bag will be
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            conns = {topic: writer.add_connection(topic, kind, typestore=ts) for topic, kind in TOPICS.items()}
            for topic, t, msg in _messages(log, ts):
                writer.write(conns[topic], int(round(t * 1e9)), ts.serialize_cdr(msg, TOPICS[topic]))
        for f in bag.iterdir():
            f.rename(work / f.name)
        bag.rmdir()
    return next(out.glob("*.mcap"))


def _messages(log: RunLog, ts) -> Iterator[tuple[str, float, object]]:
    """(topic, t s, message) in time order."""
    T = ts.types
    events: list[tuple[float, int, str, object]] = []

    def add(t: float, topic: str, msg) -> None:
        events.append((float(t), len(events), topic, msg))

    def header(t: float, frame: str):
        sec = math.floor(t)
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=int(sec), nanosec=int(
            round((t - sec) * 1e9)) % 1_000_000_000), frame_id=frame)

    def pose(x: float, y: float, yaw: float):
        return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
                                           orientation=_quaternion(T, yaw))

    def path(t: float, xy: np.ndarray, yaws=None):
        if yaws is None:
            yaws = polyline_headings(xy) if len(xy) > 1 else np.zeros(len(xy))
        return T["nav_msgs/msg/Path"](header=header(t, MAP), poses=[
            T["geometry_msgs/msg/PoseStamped"](header=header(t, MAP), pose=pose(x, y, a))
            for (x, y), a in zip(xy, yaws, strict=True)])

    string = T["std_msgs/msg/String"]
    t0 = 0.0  # a run starts at t = 0 (its first frame; the first odometry sample is one tick later)
    add(t0, "/instruction", string(data=log.instruction))
    add(t0, "/path/reference", path(t0, np.asarray(log.reference, float)[:, :2]))
    cov = np.zeros(36)
    last_path = -math.inf
    for k, (t, x, y, yaw, u, v, r) in enumerate(log.odometry):
        odom = T["nav_msgs/msg/Odometry"](
            header=header(t, MAP), child_frame_id=BASE,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(x, y, yaw), covariance=cov),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=float(u), y=float(v), z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=float(r))), covariance=cov))
        add(t, "/odom", odom)
        add(t, "/tf", T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
            header=header(t, MAP), child_frame_id=BASE, transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=0.0),
                rotation=_quaternion(T, yaw)))]))
        if t - last_path >= 1.0 or k == len(log.odometry) - 1:
            track = log.odometry[:k + 1][::-1][::PATH_EVERY][::-1]  # every PATH_EVERY-th sample, the newest kept
            add(t, "/path/executed", path(t, track[:, 1:3], track[:, 3]))
            last_path = t
    for t, waypoints in log.decisions:
        add(t, "/path/predicted", path(t, waypoints))
    w, h = log.image_size
    for k, (t, jpeg, phase, true_phase, box) in enumerate(log.frames):
        if not (math.isfinite(t) and (box is None or np.isfinite(box).all())):
            raise ExportError(f"the run's frame {k} holds NaN or infinite values (its time or box); nothing is written")
        add(t, "/camera/image/compressed", T["sensor_msgs/msg/CompressedImage"](
            header=header(t, CAMERA), format="jpeg", data=np.frombuffer(jpeg, np.uint8)))
        add(t, "/phase", string(data=str(phase)))
        add(t, "/phase/true", string(data=str(true_phase)))
        add(t, "/camera/grounding", _box_marker(T, header(t, CAMERA), box))
    events.sort(key=lambda e: (e[0], e[1]))
    for t, _, topic, msg in events:
        yield topic, t, msg


def _quaternion(T, yaw: float):
    x, y, z, w = yaw_quaternion(yaw)
    return T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)


def _box_marker(T, header, box):
    """The target's box as an image polygon (pixels), or a removal while there is none."""
    marker = T["visualization_msgs/msg/ImageMarker"]
    point, color = T["geometry_msgs/msg/Point"], T["std_msgs/msg/ColorRGBA"]
    green = color(r=0.0, g=1.0, b=0.4, a=1.0)
    none = T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0)
    if box is None:
        return marker(header=header, ns="grounding", id=0, type=marker.POLYGON, action=marker.REMOVE,
                      position=point(x=0.0, y=0.0, z=0.0), scale=2.0, outline_color=green, filled=0,
                      fill_color=color(r=0.0, g=0.0, b=0.0, a=0.0), lifetime=none, points=[], outline_colors=[])
    x0, y0, x1, y1 = (float(v) for v in box)
    corners = [point(x=x0, y=y0, z=0.0), point(x=x1, y=y0, z=0.0), point(x=x1, y=y1, z=0.0), point(x=x0, y=y1, z=0.0)]
    return marker(header=header, ns="grounding", id=0, type=marker.POLYGON, action=marker.ADD,
                  position=point(x=(x0 + x1) / 2, y=(y0 + y1) / 2, z=0.0), scale=2.0, outline_color=green, filled=0,
                  fill_color=color(r=0.0, g=0.0, b=0.0, a=0.0), lifetime=none, points=corners, outline_colors=[])


def read_record(path: str | Path) -> EpisodeRecord:
    """An episode record written by ``eval closed-loop`` or ``demo`` (named error otherwise)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:  # ValueError: bad UTF-8, not JSON, a 5,000-digit number
        raise ExportError(f"{path}: cannot read an episode record ({exc})") from None
    except RecursionError:
        raise ExportError(f"{path}: nested too deeply to be an episode record rivervln wrote") from None
    try:
        return EpisodeRecord.from_dict(data)
    except RecordFormatError as exc:
        raise RecordFormatError(f"{path}: {exc}") from None
