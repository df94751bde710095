"""``rivervln export-mcap``: a dataset route or a closed-loop episode as a ROS 2 bag (MCAP storage).

The bag is written with ``rosbags`` (its ROS 2 Humble type store gives the standard message
definitions and the CDR encoding) as a rosbag2 folder: ``metadata.yaml`` and one ``.mcap`` file,
which ``ros2 bag play`` replays and Foxglove or RViz open. Frames (``ros_messages``): ``map`` ->
``odom`` -> ``base_link`` -> ``camera`` -> ``camera_optical``, as REP-105 chains them and REP-103
orients them.

Topics: ``/camera/image/compressed`` (sensor_msgs/CompressedImage, the JPEG frames, in
``camera_optical``) with ``/camera/camera_info`` (sensor_msgs/CameraInfo of the camera model, one per
frame), ``/odom`` (nav_msgs/Odometry in ``odom``, body-frame twist), ``/tf`` (odom -> base_link) and
``/tf_static`` (map -> odom, base_link -> camera, camera -> camera_optical; offered transient-local, as
tf2's static broadcaster offers it, so ``ros2 bag play`` serves it to late subscribers),
``/path/reference`` (the expert's path), ``/path/executed`` (the track so far, once a second),
``/path/predicted`` (W1..W6 of each decision; episodes only), ``/instruction`` and ``/phase``
(std_msgs/String: the agent's online phase, or the oracle's for a dataset route or an agent without
one; ``/phase/true`` the oracle's), ``/camera/grounding`` (visualization_msgs/ImageMarker: the grounded
or active target's box in pixels, removed while there is none). A topic is declared only if it has
messages.

Time: every stamp (each header's and each message's log time) is ``start_ns`` plus the run's time, one
time base: ``--time-base episode`` (``start_ns`` 0: the stamps are the run's own seconds, so tools that
show dates show 1970-01-01; the same run always gives the same bag) or ``wall`` (the run's start at the
export's wall-clock second). The run's t = 0 is its first frame; it carries odometry there too.

An episode's frames are rendered again at its observations' poses with its trial's appearance (the
renderer is deterministic, so they are the frames the agent saw up to the record's pose rounding,
0.1 mm and 1e-4 rad: a mean difference of about 0.05 grey levels).
"""

from __future__ import annotations

import io
import json
import math
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from rivervln.closed_loop.episodes import Scenario
from rivervln.closed_loop.record import EpisodeRecord, RecordFormatError
from rivervln.closed_loop.runner import appearance_seed
from rivervln.data.format import MAX_TIME, check_image_size, jpeg_bytes, read_bytes
from rivervln.errors import RiverVLNError
from rivervln.evaluation.ros_messages import BASE, CAMERA, MAP, ODOM, OPTICAL, Messages
from rivervln.sensors.camera import CameraModel
from rivervln.utils.bounded_read import MAX_DATA_FILE_BYTES, read_text_bounded
from rivervln.utils.folder_lock import build_then_rename

TOPICS = {
    "/camera/image/compressed": "sensor_msgs/msg/CompressedImage", "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
    "/odom": "nav_msgs/msg/Odometry", "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
    "/path/reference": "nav_msgs/msg/Path", "/path/executed": "nav_msgs/msg/Path",
    "/path/predicted": "nav_msgs/msg/Path", "/instruction": "std_msgs/msg/String", "/phase": "std_msgs/msg/String",
    "/phase/true": "std_msgs/msg/String", "/camera/grounding": "visualization_msgs/msg/ImageMarker",
}
FRAMES = (MAP, ODOM, BASE, CAMERA, OPTICAL)
TIME_BASES = ("episode", "wall")
PATH_EVERY = 5  # odometry samples per pose of /path/executed (0.5 s of an episode's 10 Hz track)


class ExportError(RiverVLNError, ValueError):
    """What to export is not a dataset route or an episode record, or the output cannot be written."""


class RunLog:
    """A run as timed samples, the one input of the bag writer: ``odometry`` (N, 7) rows (t s, x m, y m,
    yaw rad, u m/s, v m/s, r rad/s), ``frames`` [(t, jpeg bytes, phase, true phase, box px | None)],
    ``decisions`` [(t, (6, 2) world waypoints)], the reference path (M, 2), the instruction and the
    camera (``camera``: its model, for /tf_static and CameraInfo; by default the network's camera at
    ``image_size``)."""

    def __init__(self, instruction: str, odometry: np.ndarray, reference: np.ndarray, frames: Iterator,
                 decisions: list, image_size: tuple[int, int], camera: CameraModel | None = None):
        odometry, reference = np.asarray(odometry, float), np.asarray(reference, float)
        _check_finite("odometry", odometry)
        _check_finite("reference path", reference)
        if odometry.ndim != 2 or odometry.shape[1] != 7 or not len(odometry) or reference.ndim != 2 \
                or reference.shape[1] < 2 or not len(reference):
            raise ExportError(f"the run's odometry is (N >= 1, 7) rows and its reference path (M >= 1, 2); got "
                              f"{odometry.shape} and {reference.shape}")
        for i, (t, waypoints) in enumerate(decisions):
            if not (math.isfinite(t) and np.isfinite(waypoints).all()):
                raise ExportError(f"the run's decision {i} holds NaN or infinite values (its time or waypoints); "
                                  "re-run the episode")
            if np.ndim(waypoints) != 2 or np.shape(waypoints)[1] != 2:
                raise ExportError(f"the run's decision {i} has waypoints of shape {np.shape(waypoints)}, not (K, 2)")
        camera = camera or CameraModel(*image_size)
        if (camera.width, camera.height) != tuple(image_size):
            raise ExportError(f"the frames are {image_size[0]}x{image_size[1]} but the camera model is "
                              f"{camera.width}x{camera.height}")
        self.instruction, self.odometry, self.reference = instruction, odometry, reference
        self.frames, self.decisions, self.image_size, self.camera = frames, decisions, image_size, camera


def _check_time(what: str, t: float) -> None:
    """A stamp the bag can carry: from the run's start (0) to MAX_TIME s (a negative one does not fit
    ROS time's unsigned seconds; 1e300 none at all)."""
    if not 0.0 <= float(t) <= MAX_TIME:
        raise ExportError(f"the run's {what} is at t = {t!r:.40} s, not in [0, {MAX_TIME:g}]: no bag stamp; re-run "
                          "or rebuild it")


def _check_finite(name: str, values: np.ndarray) -> None:
    if values.size and not np.isfinite(values).all():
        row = int(np.flatnonzero(~np.isfinite(values).all(axis=-1))[0]) if values.ndim == 2 else 0
        raise ExportError(f"the run's {name} holds NaN or infinite values (first at row {row}); a bag of "
                          "it would place the vessel nowhere. Rebuild or re-run the episode")


def episode_log(record: EpisodeRecord, renderer) -> RunLog:
    """The run of a closed-loop episode record, its frames rendered again at its observations. The
    record's 10 Hz track starts one control tick after t = 0; the scenario's start state is its row at
    t = 0 (the first frame's time), so odometry covers every frame."""
    scenario = Scenario(record.spec)
    renderer.load_world(scenario.world)
    renderer.randomize(appearance_seed(record.spec))
    w, h = renderer.camera.width, renderer.camera.height
    traj = record.trajectory
    _check_finite("trajectory", traj)
    odometry = np.column_stack([traj[:, 6], traj[:, :6]])
    if not len(odometry) or odometry[0, 0] > 0:
        x, y, yaw, u = np.asarray(scenario.start_state, float)[:4]
        odometry = np.vstack([np.round([[0.0, x, y, yaw, u, 0.0, 0.0]], 4), odometry.reshape(-1, 7)])

    def frames():
        for o in record.observations:
            box = None if o.grounded_box is None else np.asarray(o.grounded_box) * [w, h, w, h]
            yield o.t, jpeg_bytes(renderer.render(np.asarray(o.pose)).rgb), o.phase or o.true_phase, o.true_phase, box

    decisions = [(d["t"], np.asarray(d["waypoints"], float)[:, :2]) for d in record.decisions]
    return RunLog(record.instruction, odometry, record.reference_path, frames(), decisions, (w, h), renderer.camera)


def route_log(episode, instruction: int = 0) -> RunLog:
    """The run of a dataset route (a loader ``Episode``): its frames as stored, the oracle's phases and
    the active target's box, with the expert's trajectory (its states evenly spaced over the route's
    ``duration_s``: 20 Hz for the expert, 10 Hz for a rollout; its last state is the last frame's)."""
    plans = episode.plans
    if not 0 <= instruction < len(plans):
        raise ExportError(f"route {episode.route_id} has instructions 0..{len(plans) - 1}; got {instruction}")
    f = episode.frames
    states = episode.expert_states  # x, y, yaw, u, v, r at 20 Hz
    duration = episode.meta["summary"].get("duration_s")
    if isinstance(duration, bool) or not isinstance(duration, int | float) or not 0 < duration < math.inf:
        raise ExportError(f"route {episode.route_id}: its summary's duration_s is {duration!r}, not a positive "
                          "number of seconds; rebuild the route")
    odometry = np.column_stack([np.linspace(0.0, float(duration), len(states)), states])
    from PIL import Image

    def frames():
        for k in range(episode.n_frames):
            data = read_bytes(episode.image_path(k), "image", MAX_DATA_FILE_BYTES)  # a regular file, bounded
            active = [b for b in episode.boxes(k) if b.get("active")]
            box = np.asarray(active[0]["box"], float) if active else None
            yield float(f["t"][k]), data, str(f["phase"][k]), str(f["phase"][k]), box

    first = episode.image_path(0)
    with Image.open(io.BytesIO(read_bytes(first, "image", MAX_DATA_FILE_BYTES))) as im:  # the header only
        size = im.size
    check_image_size(*size, str(first))
    return RunLog(plans[instruction].instruction, odometry, episode.reference_path, frames(), [], size)


def time_base_start(time_base: str) -> int:
    """The ns stamp of a run's t = 0 under ``time_base`` (``TIME_BASES``)."""
    if time_base == "episode":
        return 0
    if time_base == "wall":
        return time.time_ns() // 1_000_000_000 * 1_000_000_000  # the export's wall-clock second
    raise ExportError(f"time base {time_base!r} is not one of {list(TIME_BASES)}")


def write_bag(log: RunLog, out: str | Path, start_ns: int = 0) -> Path:
    """Write ``log`` as a rosbag2 folder ``out`` (MCAP storage), its t = 0 stamped ``start_ns``; returns
    the .mcap file. ``out`` must not exist (rosbag2 refuses to write into a bag). The bag is written
    under ``out.partial`` by one writer and renamed to ``out`` only when whole, so a failed or killed
    export leaves no ``out`` (and a re-run clears what it left)."""
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ExportError("writing ROS 2 bags needs rosbags: pip install 'rivervln[ros]'") from None

    out = Path(out)
    if out.exists():
        raise ExportError(f"{out} exists; a bag is written into a new folder")
    if isinstance(start_ns, bool) or not isinstance(start_ns, int) or not 0 <= start_ns < 2**62:
        raise ExportError(f"the start stamp is a whole number of ns from 0 to 2**62; got {start_ns!r}")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with build_then_rename(out, "export-mcap") as work:
        bag = work / out.name  # rosbag2 writes only into a folder of its own, named as the bag will be
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            conns: dict = {}
            for topic, ns, msg in _messages(log, Messages(ts), start_ns):
                if topic not in conns:  # a topic is declared with its first message, so none is empty
                    conns[topic] = writer.add_connection(topic, TOPICS[topic], typestore=ts,
                                                         offered_qos_profiles=_qos(topic))
                writer.write(conns[topic], ns, ts.serialize_cdr(msg, TOPICS[topic]))
        for f in bag.iterdir():
            f.rename(work / f.name)
        bag.rmdir()
    return next(out.glob("*.mcap"))


def _qos(topic: str) -> list:
    """/tf_static as tf2's static broadcaster offers it (keep last 1, reliable, transient local); the
    recorder's defaults otherwise."""
    if topic != "/tf_static":
        return []
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    never = QosTime(0, 0)
    return [Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, never, never,
                QosLiveliness.AUTOMATIC, never, False)]


def _messages(log: RunLog, m: Messages, start_ns: int) -> Iterator[tuple[str, int, object]]:
    """(topic, stamp ns, message) in time order; each header's stamp is its message's."""
    events: list[tuple[int, int, str, object]] = []

    def stamp(t: float) -> int:
        return start_ns + int(round(float(t) * 1e9))

    def add(ns: int, topic: str, msg) -> None:
        events.append((ns, len(events), topic, msg))

    t0 = stamp(0.0)  # a run starts at t = 0, its first frame
    add(t0, "/tf_static", m.tf_static(t0, log.camera))
    add(t0, "/instruction", m.string(log.instruction))
    add(t0, "/path/reference", m.path(t0, np.asarray(log.reference, float)[:, :2]))
    last_path = -math.inf
    for k, (t, x, y, yaw, u, v, r) in enumerate(log.odometry):
        _check_time(f"odometry row {k}", t)
        ns = stamp(t)
        add(ns, "/odom", m.odometry(ns, x, y, yaw, u, v, r))
        add(ns, "/tf", m.tf(ns, x, y, yaw))
        if t - last_path >= 1.0 or k == len(log.odometry) - 1:
            track = log.odometry[:k + 1][::-1][::PATH_EVERY][::-1]  # every PATH_EVERY-th sample, the newest kept
            add(ns, "/path/executed", m.path(ns, track[:, 1:3], track[:, 3]))
            last_path = t
    for i, (t, waypoints) in enumerate(log.decisions):
        _check_time(f"decision {i}", t)
        ns = stamp(t)
        add(ns, "/path/predicted", m.path(ns, waypoints))
    for k, (t, jpeg, phase, true_phase, box) in enumerate(log.frames):
        if not (math.isfinite(t) and (box is None or np.isfinite(box).all())):
            raise ExportError(f"the run's frame {k} holds NaN or infinite values (its time or box); nothing is written")
        _check_time(f"frame {k}", t)
        if box is not None and np.shape(box) != (4,):
            raise ExportError(f"the run's frame {k} has a box of shape {np.shape(box)}, not (4,); nothing is written")
        ns = stamp(t)
        add(ns, "/camera/image/compressed", m.image(ns, jpeg))
        add(ns, "/camera/camera_info", m.camera_info(ns, log.camera))
        add(ns, "/phase", m.string(phase))
        add(ns, "/phase/true", m.string(true_phase))
        add(ns, "/camera/grounding", m.box_marker(ns, box))
    events.sort(key=lambda e: (e[0], e[1]))
    for ns, _, topic, msg in events:
        yield topic, ns, msg


def read_record(path: str | Path) -> EpisodeRecord:
    """An episode record written by ``eval closed-loop`` or ``demo`` (named error otherwise)."""
    path = Path(path)
    try:
        data = json.loads(read_text_bounded(path, ExportError, "episode record"))
    except (OSError, ValueError) as exc:  # ValueError: bad UTF-8, not JSON, a 5,000-digit number
        raise ExportError(f"{path}: cannot read an episode record ({exc})") from None
    except RecursionError:
        raise ExportError(f"{path}: nested too deeply to be an episode record rivervln wrote") from None
    try:
        return EpisodeRecord.from_dict(data)
    except RecordFormatError as exc:
        raise RecordFormatError(f"{path}: {exc}") from None
