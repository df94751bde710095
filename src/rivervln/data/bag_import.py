"""``rivervln import-bag``: a recorded USV run (a ROS 2 bag, an MCAP file or a ROS 1 bag) as a dataset route.

The run's camera and odometry become a one-route dataset in RiverVLN's format, so ``rivervln
features`` and ``rivervln eval offline`` score a policy on it (Table I's protocol against the run's
own track). Read with ``rosbags``' AnyReader: a rosbag2 folder (sqlite3 or MCAP storage), a bare
``.mcap`` file or a ROS 1 ``.bag``.

- ``--odom-topic``: ``nav_msgs/msg/Odometry`` (pose in the world frame, twist in the body frame as
  ROS defines it; REP-103 x forward, y left, yaw counter-clockwise).
- ``--image-topic``: ``sensor_msgs/msg/CompressedImage`` (JPEG or PNG) or ``sensor_msgs/msg/Image``
  (rgb8, bgr8, rgba8, bgra8, mono8). Frames are centre-cropped to 16:9 and resized to the network's
  512x288, then stored as the dataset's JPEG q92.
- One frame per metre of travel, as the dataset's: the first image, then after each kept image the
  one nearest a metre further along the track (among those half a metre to 1.5 m further; after a gap
  with none, the first beyond it), and the run's last image (as the dataset keeps its route's final
  state), each at the odometry interpolated to the image's stamp. A bag whose images are already about
  a metre apart (``rivervln export-mcap``'s) keeps every one.
- Times are the messages' log times, counted in whole nanoseconds from the first odometry message
  (so a run stamped in wall-clock time keeps its nanoseconds); images before it or after the last
  odometry message are left out.
- The instruction is decomposed by the rule decomposer into the route's plan. ``--phase-topic``
  (``std_msgs/msg/String``, phase names) labels each frame with the latest phase at its time; without
  it every frame carries the plan's first phase and the route's source says ``"phases": "unlabelled"``.
- There is no world: ``"world"`` is null, no grounding boxes (``target_id`` -1), and the reference
  path the training targets are measured against is the run's own track.
- A run a surface vessel cannot have made is refused, before anything is written: odometry that is
  not finite, that moves faster than ``MAX_SPEED`` between two messages (a position glitch), or that
  has a gap over ``MAX_GAP`` (a clock jump); images that are empty or do not decode. So the time and
  memory an import takes are bounded by the bag's own size, not by the distance it claims.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from rivervln.data.format import (
    EPISODE_FORMAT,
    FORMAT_NAME,
    FORMAT_VERSION,
    FRAME_COLUMNS,
    IMAGE_SIZE,
    SPLITS,
    DatasetFormatError,
    jpeg_bytes,
)
from rivervln.data.integrity import folder_checksums, manifest_checksums
from rivervln.geometry import increments_from_poses
from rivervln.tasks.plan import PHASES, PhasePlan
from rivervln.utils.atomic import write_json_atomic
from rivervln.utils.folder_lock import build_then_rename

FRAME_SPACING = 1.0  # m of travel between frames, as the dataset's
ROUTE_ID = "bag_0000"
MAX_SPEED = 30.0  # m/s between two odometry messages: faster than any surface vessel, so a glitch
MAX_GAP = 10.0  # s between two odometry messages: longer is a clock jump or a paused recording


class BagImportError(DatasetFormatError):
    """The bag cannot be read, lacks a topic, has one of another type, or has too little of the run."""


def import_bag(bag: str | Path, out: str | Path, image_topic: str, odom_topic: str, plan: PhasePlan,
               phase_topic: str | None = None, split: str = "test-unseen") -> dict:
    """Write the run in ``bag`` as a one-route dataset at ``out`` (a new folder; built under
    ``out.partial``, then renamed) following ``plan`` (the instruction's); returns the route's summary."""
    if split not in SPLITS:
        raise BagImportError(f"unknown split {split!r}; the splits are {list(SPLITS)}")
    out = Path(out)
    if out.exists():
        raise BagImportError(f"{out} exists; import into a new folder")
    odometry, images, phases = _read(Path(bag), image_topic, odom_topic, phase_topic)
    with build_then_rename(out, "import-bag") as work:
        summary = _write(work, odometry, images, phases, plan, split, {
            "kind": "bag", "bag": Path(bag).name, "image_topic": image_topic, "odom_topic": odom_topic,
            "phase_topic": phase_topic, "phases": "topic" if phase_topic else "unlabelled"})
    return summary


def _read(bag: Path, image_topic: str, odom_topic: str, phase_topic: str | None):
    """(odometry (N, 7) rows t, x, y, yaw, u, v, r; images [(t s, (288, 512, 3) uint8)]; phases [(t, name)])."""
    try:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise BagImportError("reading bags needs rosbags: pip install 'rivervln[ros]'") from None
    wanted = {odom_topic: ("nav_msgs/msg/Odometry",), image_topic: ("sensor_msgs/msg/CompressedImage",
                                                                  "sensor_msgs/msg/Image")}
    if phase_topic:
        wanted[phase_topic] = ("std_msgs/msg/String",)
    odometry, images, phases = [], [], []
    try:
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            found = {c.topic: _ros2_name(c.msgtype) for c in reader.connections}
            for topic, kinds in wanted.items():
                if topic not in found:
                    raise BagImportError(f"{bag} has no topic {topic}; it has {sorted(found)}")
                if found[topic] not in kinds:
                    raise BagImportError(f"{bag}: {topic} is {found[topic]}, expected {' or '.join(kinds)}")
            conns = [c for c in reader.connections if c.topic in wanted]
            for conn, stamp, raw in reader.messages(connections=conns):
                kind = _ros2_name(conn.msgtype)
                msg = reader.deserialize(raw, kind)
                if conn.topic == odom_topic:
                    p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
                    yaw = np.arctan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y ** 2 + q.z ** 2))
                    odometry.append((int(stamp), (p.x, p.y, yaw, tw.linear.x, tw.linear.y, tw.angular.z)))
                elif conn.topic == image_topic:
                    images.append((int(stamp), _image(msg, kind)))
                else:
                    phases.append((int(stamp), str(msg.data)))
    except AnyReaderError as exc:
        raise BagImportError(f"{bag}: cannot read it as a ROS 1 or ROS 2 bag or an MCAP file ({exc})") from None
    if len(odometry) < 2 or not images:
        raise BagImportError(f"{bag}: too little of the run ({len(odometry)} odometry messages, {len(images)} images)")
    odometry.sort(key=lambda m: m[0])
    t0 = odometry[0][0]  # ns: times count from the first odometry message, in whole ns (exact for any clock)
    seconds = lambda ns: (ns - t0) / 1e9  # noqa: E731
    odo = np.array([(seconds(ns), *state) for ns, state in odometry], float)
    images = [(seconds(ns), rgb) for ns, rgb in sorted(images, key=lambda m: m[0])]
    phases = sorted((seconds(ns), name) for ns, name in phases)
    _check_motion(bag, odo)
    unknown = sorted({name for _, name in phases} - set(PHASES))
    if unknown:
        raise BagImportError(f"{bag}: {phase_topic} says phase name(s) {unknown[:5]} that are none of "
                             f"{list(PHASES)}")
    odo[:, 3] = np.unwrap(odo[:, 3])
    return odo, images, phases


def _check_motion(bag: Path, odo: np.ndarray) -> None:
    """Refuse odometry no surface vessel produces (rows t, x, y, yaw, u, v, r; sorted by t)."""
    bad = ~np.isfinite(odo).all(axis=1)
    if bad.any():
        raise BagImportError(f"{bag}: odometry message {int(np.flatnonzero(bad)[0])} has a non-finite value")
    dt = np.diff(odo[:, 0])
    step = np.hypot(*np.diff(odo[:, 1:3], axis=0).T)
    if (dt > MAX_GAP).any():
        k = int(np.argmax(dt))
        raise BagImportError(f"{bag}: the odometry has a gap of {dt[k]:.6g} s after t = {odo[k, 0] - odo[0, 0]:.2f} s "
                             f"(more than {MAX_GAP:g} s: a clock jump or a paused recording); import the "
                             "run in parts")
    fast = step > MAX_SPEED * np.maximum(dt, 1e-3)
    if fast.any():
        k = int(np.flatnonzero(fast)[0])
        raise BagImportError(f"{bag}: the odometry jumps {step[k]:.6g} m in {dt[k]:.3g} s at t = "
                             f"{odo[k, 0] - odo[0, 0]:.2f} s (faster than {MAX_SPEED:g} m/s: a position glitch)")


def _ros2_name(msgtype: str) -> str:
    """``pkg/msg/Type`` for ``pkg/Type`` too (ROS 1 and some MCAP writers name schemas so)."""
    pkg, _, rest = msgtype.partition("/")
    return msgtype if rest.startswith("msg/") else f"{pkg}/msg/{rest}"


def _image(msg, msgtype: str) -> np.ndarray:
    """The message's picture as RGB, centre-cropped to 16:9 and resized to the network's size."""
    from PIL import Image

    if msgtype.endswith("CompressedImage"):
        try:
            img = Image.open(io.BytesIO(bytes(msg.data))).convert("RGB")
        except (OSError, ValueError, Image.DecompressionBombError) as exc:
            raise BagImportError(f"a compressed image does not decode ({type(exc).__name__}: {exc})") from None
    else:
        channels = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}
        if msg.encoding not in channels:
            raise BagImportError(f"image encoding {msg.encoding!r} is not one of {sorted(channels)}")
        c = channels[msg.encoding]
        h, w, step = int(msg.height), int(msg.width), int(msg.step)
        if h < 1 or w < 1 or step < w * c or len(msg.data) != h * step:
            raise BagImportError(f"a raw image of {w}x{h} ({msg.encoding}, step {step}) has {len(msg.data)} "
                                 f"bytes; it needs height x step = {h * step} with step >= {w * c}")
        a = np.frombuffer(bytes(msg.data), np.uint8).reshape(h, step)[:, :w * c]
        a = a.reshape(h, w, c)
        a = a[..., [2, 1, 0]] if msg.encoding.startswith("bgr") else a[..., :3] if c > 1 else np.repeat(a, 3, -1)
        img = Image.fromarray(np.ascontiguousarray(a))
    w, h = img.size
    if w < 16 or h < 9:
        raise BagImportError(f"an image of {w}x{h} pixels is too small for a 16:9 frame")
    tw, th = IMAGE_SIZE
    cw, ch = (w, round(w * th / tw)) if w * th <= h * tw else (round(h * tw / th), h)
    left, top = (w - cw) // 2, (h - ch) // 2
    return np.asarray(img.crop((left, top, left + cw, top + ch)).resize((tw, th), Image.BILINEAR))


def frame_picks(travel: np.ndarray) -> list[int]:
    """Which images to keep, from their travel (m, non-decreasing in time order): the first; after
    each kept one, the one nearest ``FRAME_SPACING`` further among those 0.5 to 1.5 spacings further
    (the first beyond, after a gap with none); and the last."""
    if not len(travel):
        return []
    kept = [0]
    while True:
        base = travel[kept[-1]]
        lo = max(int(np.searchsorted(travel, base + FRAME_SPACING / 2)), kept[-1] + 1)
        if lo >= len(travel):
            break
        hi = int(np.searchsorted(travel, base + 1.5 * FRAME_SPACING, side="right"))
        kept.append(lo + int(np.argmin(np.abs(travel[lo:hi] - base - FRAME_SPACING))) if hi > lo else lo)
    if kept[-1] != len(travel) - 1:
        kept.append(len(travel) - 1)
    return kept


def _write(work: Path, odo: np.ndarray, images: list, phases: list, plan: PhasePlan, split: str, source: dict) -> dict:
    t0 = odo[0, 0]
    travel = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(odo[:, 1:3], axis=0).T))])
    at = lambda t, col: float(np.interp(t, odo[:, 0], col))  # noqa: E731
    inside = [(t, at(t, travel), rgb) for t, rgb in images if odo[0, 0] <= t <= odo[-1, 0]]
    kept = [inside[i] for i in frame_picks(np.array([s for _, s, _ in inside]))] if inside else []
    if len(kept) < 2 or kept[-1][1] - kept[0][1] < FRAME_SPACING / 2:
        raise BagImportError(f"only {len(kept)} frame(s) over {kept[-1][1] - kept[0][1] if kept else 0:.2f} m "
                             "within the odometry's time span: a route needs two a metre apart")
    route = work / "routes" / ROUTE_ID
    (route / "images").mkdir(parents=True)
    states = np.array([[at(t, odo[:, c]) for c in range(1, 7)] for t, _, _ in kept])
    inc = np.vstack([np.zeros(3), increments_from_poses(states[:, :3])])
    names = [p.phase for p in plan.phases]
    cols: dict[str, list] = {name: [] for name in FRAME_COLUMNS}
    index, heard, said = 0, 0, None
    for k, ((t, s, rgb), state) in enumerate(zip(kept, states, strict=True)):
        name = f"{k:05d}.jpg"
        (route / "images" / name).write_bytes(jpeg_bytes(rgb))
        while heard < len(phases) and phases[heard][0] <= t:  # the latest phase said by the frame's time
            said, heard = phases[heard][1], heard + 1
        if said in names[index:]:
            index = names.index(said, index)  # phases only move forward through the plan
        row = {"frame": k, "t": t - t0, "travel": s, "x": state[0], "y": state[1], "yaw": state[2], "u": state[3],
               "v": state[4], "r": state[5], "dx": inc[k, 0], "dy": inc[k, 1], "dyaw": inc[k, 2],
               "phase_index": index, "phase": names[index], "target_id": -1, "boxes": "[]", "image": name}
        for key, value in row.items():
            cols[key].append(value)
    schema = pa.schema([(name, getattr(pa, kind)()) for name, (kind, _) in FRAME_COLUMNS.items()])
    pq.write_table(pa.table(cols, schema=schema), route / "frames.parquet", compression="zstd")
    steps = max(1, int(np.ceil((odo[-1, 0] - t0) / 0.05 - 1e-9)))  # the odometry evenly at about 20 Hz, as the
    grid = np.linspace(t0, odo[-1, 0], steps + 1)  # dataset keeps trajectories, from the first to the last state
    trajectory = np.column_stack([np.interp(grid, odo[:, 0], odo[:, c]) for c in range(1, 7)])
    summary = {"route_id": ROUTE_ID, "split": split, "task": "imported", "world_seed": None, "family": None,
               "frames": len(kept), "instructions": 1, "length_m": float(travel[-1]), "phases": len(names),
               "phase_names": names, "boxes": 0, "duration_s": float(odo[-1, 0] - t0)}
    episode = {"format": EPISODE_FORMAT, "version": FORMAT_VERSION,
               "spec": {"route_id": ROUTE_ID, "split": split, "task": "imported"}, "source": source,
               "world": None, "route": None, "instructions": [plan.to_dict()],
               "expert": {"current_speed": 0.0, "reference_path": np.round(trajectory[:, :2], 4).tolist(),
                          "trajectory_20hz": np.round(trajectory, 5).tolist()},
               "summary": summary, "files": folder_checksums(route), "world_sha256": None}
    write_json_atomic(route / "episode.json", episode)
    manifest = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "scale": "imported", "seed": None,
                "splits": {s: [ROUTE_ID] if s == split else [] for s in SPLITS}, "specs": [], "complete": True,
                "episode_sha256": manifest_checksums(work, [ROUTE_ID])}
    write_json_atomic(work / "dataset.json", manifest)
    return summary
