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
- A run a surface vessel cannot have made is refused, before anything is written: odometry with a
  number that is not finite in any field (those unused too), out of range (position, altitude, twist),
  an orientation that is no unit quaternion, faster than ``MAX_SPEED`` or turning faster than
  ``MAX_YAW_RATE`` between two messages or within any 0.1 s (a position or heading glitch, a burst of
  tiny steps), or with a gap over ``MAX_GAP`` (a clock jump);
  picked images that are empty, too large (``MAX_IMAGE_PIXELS``) or do not decode; a bag its reader
  cannot read (damaged, truncated). The bag is read in two passes (:mod:`rivervln.data.bag_reader`):
  the odometry and the images' stamps, then only the picked images, each written as it is decoded. So
  the time and memory an import takes are bounded by the bag's own size and the frames it keeps, not
  by the distance it claims or the images it holds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from rivervln.data.bag_reader import MAX_GAP, MAX_IMAGE_PIXELS, MAX_SPEED, BagImportError, picked_images, scan_bag
from rivervln.data.format import EPISODE_FORMAT, FORMAT_NAME, FORMAT_VERSION, FRAME_COLUMNS, SPLITS, jpeg_bytes
from rivervln.data.integrity import folder_checksums, manifest_checksums
from rivervln.geometry import increments_from_poses
from rivervln.tasks.plan import PhasePlan
from rivervln.tasks.splits import TEST_UNSEEN
from rivervln.utils.atomic import write_json_atomic
from rivervln.utils.folder_lock import build_then_rename

FRAME_SPACING = 1.0  # m of travel between frames, as the dataset's
ROUTE_ID = "bag_0000"
__all__ = ["MAX_GAP", "MAX_IMAGE_PIXELS", "MAX_SPEED", "BagImportError", "frame_picks", "import_bag"]


def import_bag(bag: str | Path, out: str | Path, image_topic: str, odom_topic: str, plan: PhasePlan,
               phase_topic: str | None = None, split: str = TEST_UNSEEN) -> dict:
    """Write the run in ``bag`` as a one-route dataset at ``out`` (a new folder; built under
    ``out.partial``, then renamed) following ``plan`` (the instruction's); returns the route's summary."""
    if split not in SPLITS:
        raise BagImportError(f"unknown split {split!r}; the splits are {list(SPLITS)}")
    out = Path(out)
    if out.exists():
        raise BagImportError(f"{out} exists; import into a new folder")
    bag = Path(bag)
    odometry, image_times, ordinals, phases = scan_bag(bag, image_topic, odom_topic, phase_topic)
    kept = _pick(odometry, image_times, ordinals)
    with build_then_rename(out, "import-bag") as work:
        route = work / "routes" / ROUTE_ID
        (route / "images").mkdir(parents=True)
        for k, rgb in picked_images(bag, image_topic, {n: k for k, (_, _, n) in enumerate(kept)}):
            (route / "images" / f"{k:05d}.jpg").write_bytes(jpeg_bytes(rgb))  # each as it is decoded
        summary = _write(work, odometry, kept, phases, plan, split, {
            "kind": "bag", "bag": bag.name, "image_topic": image_topic, "odom_topic": odom_topic,
            "phase_topic": phase_topic, "phases": "topic" if phase_topic else "unlabelled"})
    return summary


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


def _travel(odo: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(odo[:, 1:3], axis=0).T))])


def _pick(odo: np.ndarray, image_times: np.ndarray, ordinals: np.ndarray) -> list[tuple[float, float, int]]:
    """The frames to keep, from the images' times alone: [(t s, travel m, the image's ordinal in the bag)]."""
    inside = (image_times >= odo[0, 0]) & (image_times <= odo[-1, 0])
    times, ordinals = image_times[inside], ordinals[inside]
    travel = np.interp(times, odo[:, 0], _travel(odo))
    kept = [(float(times[i]), float(travel[i]), int(ordinals[i])) for i in frame_picks(travel)]
    if len(kept) < 2 or kept[-1][1] - kept[0][1] < FRAME_SPACING / 2:
        raise BagImportError(f"only {len(kept)} frame(s) over {kept[-1][1] - kept[0][1] if kept else 0:.2f} m "
                             "within the odometry's time span: a route needs two a metre apart")
    return kept


def _write(work: Path, odo: np.ndarray, kept: list, phases: list, plan: PhasePlan, split: str, source: dict) -> dict:
    """The route's frame table, episode and the manifest, around the frames' images written already."""
    t0 = odo[0, 0]
    travel = _travel(odo)
    at = lambda t, col: float(np.interp(t, odo[:, 0], col))  # noqa: E731
    route = work / "routes" / ROUTE_ID
    states = np.array([[at(t, odo[:, c]) for c in range(1, 7)] for t, _, _ in kept])
    inc = np.vstack([np.zeros(3), increments_from_poses(states[:, :3])])
    names = [p.phase for p in plan.phases]
    cols: dict[str, list] = {name: [] for name in FRAME_COLUMNS}
    index, heard, said = 0, 0, None
    for k, ((t, s, _), state) in enumerate(zip(kept, states, strict=True)):
        name = f"{k:05d}.jpg"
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
