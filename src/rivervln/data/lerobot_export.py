"""``rivervln dataset export --format lerobot``: a RiverVLN dataset as a LeRobot dataset (format v3.0).

Matched against LeRobot's ``codebase_version`` "v3.0" (the format of lerobot >= 0.4; read from its
source: ``datasets/utils.py`` / ``feature_utils.py`` ``create_empty_dataset_info`` and
``DEFAULT_FEATURES``, ``dataset_metadata.py``, ``compute_stats.py``, ``configs/video.py``):

- ``meta/info.json`` (codebase_version, robot_type, totals, chunks_size, file size limits, fps, splits,
  the data and video path templates, features), ``meta/stats.json`` (min, max, mean, std, count and
  the quantiles q01..q99 per feature; the camera per channel in [0, 1], shape (3, 1, 1), from a
  subsample of frames at a quarter of the resolution, without quantiles),
  ``meta/tasks.parquet`` (task_index indexed by the task text), ``meta/episodes/chunk-000/file-000.parquet``
  (one row per episode: its data and video location, index range and ``stats/<feature>/<stat>``);
- ``data/chunk-000/file-000.parquet``: one row per frame, a column per non-video feature;
- ``videos/observation.images.front/chunk-CCC/file-FFF.mp4``: one AV1 file (libsvtav1, yuv420p, g 2,
  crf 30: LeRobot's encoder defaults) per episode. SVT-AV1 prints its banner and settings (some 40
  "Svt[info]" lines) and the same three warnings straight to the process's stderr at every encoder's
  start, past ffmpeg's and PyAV's log levels, so while an episode encodes, stderr (file descriptor 2)
  goes to a temporary file; afterwards its lines are passed on, less the ``Svt[info]`` ones and each
  ``Svt[warn]`` line after its first in the export (errors and anything else pass).

An episode is one route with one of its instructions (the task). LeRobot needs a constant frame rate;
the dataset's frames are one per metre of travel (about 0.5-0.7 s apart at the expert's speed), so
the export declares FPS and gives each frame's true time in ``observation.time``. Features: the
camera; ``observation.state`` world pose and body velocities (x m, y m, yaw rad, u m/s, v m/s, r rad/s);
``observation.motion`` the body-frame increment since the previous frame (dx m, dy m, dyaw rad);
``observation.phase`` the true phase one-hot over PHASES; ``observation.grounding`` the active
target's normalised box and a visible flag; ``action`` the six training targets (the clean expert's
intent, body-frame dx, dy, dyaw per step, flattened).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from rivervln.data.format import SPLITS, DatasetFormatError
from rivervln.data.loader import RiverVLNDataset
from rivervln.tasks.plan import PHASES
from rivervln.utils.atomic import write_json_atomic
from rivervln.utils.folder_lock import build_then_rename

CODEBASE_VERSION = "v3.0"
FPS = 2
CAMERA = "observation.images.front"
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
VIDEO_OPTIONS = {"g": "2", "crf": "30", "preset": "12"}
INSTRUCTION_CHOICES = ("all", "first")
_DEFAULTS = {name: {"dtype": kind, "shape": [1], "names": None} for name, kind in (
    ("timestamp", "float32"), ("frame_index", "int64"), ("episode_index", "int64"), ("index", "int64"),
    ("task_index", "int64"))}


class LeRobotExportError(DatasetFormatError):
    """The export cannot be made: an output that exists, a missing encoder, an unknown choice."""


def features(height: int, width: int, codec: str = "av1") -> dict:
    """info.json's features: ours first, LeRobot's five default ones last (as its create() merges them)."""
    steps = [f"{a}{k}" for k in range(1, 7) for a in ("dx", "dy", "dyaw")]
    return {
        CAMERA: {"dtype": "video", "shape": [height, width, 3], "names": ["height", "width", "channels"],
                 "info": {"video.height": height, "video.width": width, "video.codec": codec,
                          "video.pix_fmt": "yuv420p", "video.is_depth_map": False, "video.fps": FPS,
                          "video.channels": 3, "has_audio": False}},
        "observation.state": {"dtype": "float32", "shape": [6], "names": ["x", "y", "yaw", "u", "v", "r"]},
        "observation.motion": {"dtype": "float32", "shape": [3], "names": ["dx", "dy", "dyaw"]},
        "observation.time": {"dtype": "float32", "shape": [1], "names": None},
        "observation.phase": {"dtype": "float32", "shape": [len(PHASES)], "names": list(PHASES)},
        "observation.grounding": {"dtype": "float32", "shape": [5], "names": ["x0", "y0", "x1", "y1", "visible"]},
        "action": {"dtype": "float32", "shape": [18], "names": steps},
    } | _DEFAULTS


def export_lerobot(root: str | Path, out: str | Path, splits: tuple[str, ...] = SPLITS, instructions: str = "all",
                   progress=None) -> dict:
    """Write the dataset at ``root`` as a LeRobot v3.0 dataset at ``out`` (which must not exist; it is
    built under ``out.partial`` and renamed); returns info.json. ``progress`` wraps the episode list."""
    if instructions not in INSTRUCTION_CHOICES:
        raise LeRobotExportError(f"instructions must be one of {INSTRUCTION_CHOICES}; got {instructions!r}")
    unknown = sorted(set(splits) - set(SPLITS))
    if unknown:
        raise LeRobotExportError(f"unknown split(s) {unknown}; the splits are {list(SPLITS)}")
    out = Path(out)
    if out.exists():
        raise LeRobotExportError(f"{out} exists; export into a new folder")
    try:
        import av  # noqa: F401
        import pandas  # noqa: F401
    except ImportError as exc:
        raise LeRobotExportError(f"the LeRobot export needs PyAV (video) and pandas (tasks.parquet), {exc}: "
                                 "pip install 'rivervln[lerobot]'") from None
    ds = RiverVLNDataset(root)  # each episode's split is the manifest's; an episode file that disagrees is refused
    jobs = [(ep, k, split) for split in SPLITS if split in splits for ep in ds.episodes(split)  # each episode
            for k in range(len(ep.plans))[:1 if instructions == "first" else None]]  # file read before any write
    with build_then_rename(out, "dataset export") as work:
        info = _write(work, jobs, progress or (lambda x: x))
    return info


@contextmanager
def _encoder_log_quieted(warned: set[str]) -> Iterator[None]:
    """While the block runs, stderr (fd 2, where SVT-AV1 prints) goes to a temporary file; afterwards
    its lines are passed on to stderr, less SVT-AV1's ``Svt[info]`` ones and its ``Svt[warn]`` ones
    already in ``warned`` (to which the others are added)."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no stderr to guard
        yield
        return
    with tempfile.TemporaryFile() as log:
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            log.seek(0)
            kept = []
            for line in log.read().decode("utf-8", "replace").splitlines(keepends=True):
                if line.startswith("Svt[warn]") and line not in warned:
                    warned.add(line)
                elif line.startswith(("Svt[info]", "Svt[warn]")):
                    continue
                kept.append(line)
            if kept:
                sys.stderr.write("".join(kept))
                sys.stderr.flush()


def _write(work: Path, jobs: list, progress) -> dict:
    tasks: dict[str, int] = {}
    rows: dict[str, list] = {}
    episodes: list[dict] = []
    splits: dict[str, list[int]] = {}
    height = width = None
    warned: set[str] = set()  # the encoder's warnings shown so far
    for e, (ep, k, split) in enumerate(progress(jobs)):
        task = ep.plans[k].instruction
        tasks.setdefault(task, len(tasks))
        columns, images = _frames(ep)
        height, width = images.shape[1:3]
        n, start = len(images), sum(x["length"] for x in episodes)
        columns |= {"timestamp": np.arange(n, dtype=np.float32) / FPS, "frame_index": np.arange(n),
                    "episode_index": np.full(n, e), "index": start + np.arange(n),
                    "task_index": np.full(n, tasks[task])}
        for name, values in columns.items():
            rows.setdefault(name, []).append(values)
        chunk, file = divmod(e, CHUNKS_SIZE)
        video = work / VIDEO_PATH.format(video_key=CAMERA, chunk_index=chunk, file_index=file)
        with _encoder_log_quieted(warned):
            _encode(images, video)
        stats = {name: _stats(np.asarray(v, float).reshape(n, -1)) for name, v in columns.items()}
        stats[CAMERA] = _image_stats(images)
        episodes.append({"episode_index": e, "tasks": [task], "length": n, "data/chunk_index": 0, "data/file_index": 0,
                         "dataset_from_index": start, "dataset_to_index": start + n,
                         f"videos/{CAMERA}/chunk_index": chunk, f"videos/{CAMERA}/file_index": file,
                         f"videos/{CAMERA}/from_timestamp": 0.0, f"videos/{CAMERA}/to_timestamp": n / FPS,
                         **{f"stats/{f}/{s}": np.asarray(v).tolist() for f, st in stats.items() for s, v in st.items()},
                         "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
        splits.setdefault(split, []).append(e)
    if not episodes:
        raise LeRobotExportError("no routes to export in the chosen split(s)")
    feats = features(height, width)
    _write_data(work / DATA_PATH.format(chunk_index=0, file_index=0), feats, rows)
    _write_tasks(work / "meta" / "tasks.parquet", tasks)
    path = work / "meta" / "episodes" / "chunk-000" / "file-000.parquet"
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(episodes), path, compression="snappy")
    write_json_atomic(work / "meta" / "stats.json", _global_stats(rows, work, episodes))
    info = {"codebase_version": CODEBASE_VERSION, "robot_type": "otter-usv", "total_episodes": len(episodes),
            "total_frames": sum(x["length"] for x in episodes), "total_tasks": len(tasks), "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": 100, "video_files_size_in_mb": 200, "fps": FPS,
            "splits": {s: f"{min(ix)}:{max(ix) + 1}" for s, ix in splits.items()},
            "data_path": DATA_PATH, "video_path": VIDEO_PATH, "features": feats}
    (work / "meta" / "info.json").write_text(json.dumps(info, indent=4, ensure_ascii=False))
    return info


def _frames(ep) -> tuple[dict, np.ndarray]:
    """One route's per-frame columns and its (n, H, W, 3) frames."""
    f = ep.frames
    n = ep.n_frames
    phase = np.zeros((n, len(PHASES)), np.float32)
    phase[np.arange(n), [PHASES.index(str(p)) for p in f["phase"]]] = 1.0
    columns = {
        "observation.state": np.stack([f[c] for c in ("x", "y", "yaw", "u", "v", "r")], -1).astype(np.float32),
        "observation.motion": np.stack([f[c] for c in ("dx", "dy", "dyaw")], -1).astype(np.float32),
        "observation.time": np.asarray(f["t"], np.float32)[:, None], "observation.phase": phase,
        "observation.grounding": ep.active_boxes.astype(np.float32),
        "action": ep.intent_targets.reshape(n, -1).astype(np.float32)}
    for name, values in columns.items():  # the loader refuses non-finite inputs; nothing non-finite is written
        bad = ~np.isfinite(values).all(axis=1)
        if bad.any():
            raise LeRobotExportError(f"{ep.dir}: {name} is not finite (NaN or inf) at frame "
                                     f"{int(np.flatnonzero(bad)[0])}; rebuild the route")
    return columns, np.stack([ep.image(k) for k in range(n)])


def _encode(images: np.ndarray, path: Path) -> None:
    """Constant-rate AV1 (LeRobot's defaults), frame k at pts k / FPS."""
    import av

    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libsvtav1", rate=FPS, options=VIDEO_OPTIONS)
        stream.width, stream.height, stream.pix_fmt = images.shape[2], images.shape[1], "yuv420p"
        for k, rgb in enumerate(images):
            frame = av.VideoFrame.from_ndarray(rgb, format="rgb24")
            frame.pts = k
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))


def _stats(x: np.ndarray) -> dict:
    """min, max, mean, std, count and the quantiles of (n, d) values, per dimension."""
    return {"min": x.min(0), "max": x.max(0), "mean": x.mean(0), "std": x.std(0), "count": np.array([len(x)]),
            **{f"q{round(q * 100):02d}": np.quantile(x, q, axis=0) for q in QUANTILES}}


def _image_stats(images: np.ndarray) -> dict:
    """Per-channel statistics of a subsample of frames, values in [0, 1], each of shape (3, 1, 1)."""
    sample = images[:: max(1, len(images) // 20), ::4, ::4].reshape(-1, 3) / 255.0
    return {"min": sample.min(0).reshape(3, 1, 1), "max": sample.max(0).reshape(3, 1, 1),
            "mean": sample.mean(0).reshape(3, 1, 1), "std": sample.std(0).reshape(3, 1, 1),
            "count": np.array([len(images)])}


def _global_stats(rows: dict, work: Path, episodes: list) -> dict:
    out = {name: {k: v.tolist() for k, v in _stats(np.concatenate(v).astype(float).reshape(
        sum(len(a) for a in v), -1)).items()} for name, v in rows.items()}
    camera = [{k: np.asarray(e[f"stats/{CAMERA}/{k}"]) for k in ("min", "max", "mean", "std")} | {
        "count": e["length"]} for e in episodes]
    total = sum(c["count"] for c in camera)
    mean = sum(c["mean"] * c["count"] for c in camera) / total
    var = sum((c["std"] ** 2 + (c["mean"] - mean) ** 2) * c["count"] for c in camera) / total
    out[CAMERA] = {"min": np.min([c["min"] for c in camera], 0).tolist(), "max": np.max([c["max"] for c in camera],
                   0).tolist(), "mean": mean.tolist(), "std": np.sqrt(var).tolist(), "count": [total]}
    return out


def _write_data(path: Path, feats: dict, rows: dict) -> None:
    arrays, fields = [], []
    for name, spec in feats.items():
        if spec["dtype"] == "video":
            continue
        values = np.concatenate(rows[name])
        kind = pa.float32() if spec["dtype"] == "float32" else pa.int64()
        if spec["shape"] == [1]:
            arrays.append(pa.array(values.reshape(-1).astype(kind.to_pandas_dtype())))
            fields.append(pa.field(name, kind))
        else:
            flat = pa.array(values.reshape(-1).astype(np.float32))
            arrays.append(pa.FixedSizeListArray.from_arrays(flat, spec["shape"][0]))
            fields.append(pa.field(name, pa.list_(kind, spec["shape"][0])))
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_arrays(arrays, schema=pa.schema(fields)), path, compression="snappy")


def _write_tasks(path: Path, tasks: dict[str, int]) -> None:
    import pandas as pd

    path.parent.mkdir(parents=True, exist_ok=True)
    frame = pd.DataFrame({"task_index": list(tasks.values())}, index=pd.Index(list(tasks), name="task"))
    frame.to_parquet(path)
