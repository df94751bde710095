"""Open a built dataset, validate it, and read its routes, frames and images."""

from __future__ import annotations

import io
import json
import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from PIL import Image

from rivervln.data.content import EPISODE_KEYS, check_box, check_episode, check_frames, check_schema, finite_rows
from rivervln.data.format import (
    EPISODE_FORMAT,
    FORMAT_NAME,
    FORMAT_VERSION,
    FRAME_COLUMNS,
    MAX_IMAGE_PIXELS,
    SPLITS,
    DatasetFormatError,
    check_image_size,
    inside,
    read_bytes,
    read_json,
)
from rivervln.data.integrity import EPISODE_FILE, check_bytes, identity_problems, manifest_splits
from rivervln.geometry import increments_from_poses
from rivervln.tasks import PhasePlan, Route
from rivervln.tasks.intent import HORIZON, ReferenceIntent
from rivervln.tasks.plan import PlanFormatError
from rivervln.tasks.route import RouteFormatError
from rivervln.utils.bounded_read import MAX_DATA_FILE_BYTES
from rivervln.world import World, load_world

ROUTE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,127}")  # a plain folder name under routes/
DRIFT_MIN_SPEED = 0.3  # m/s of surge below which a frame's drift angle is taken as 0


def future_increments(poses: np.ndarray, i: int, k: int = HORIZON) -> np.ndarray:
    """The ``k`` body-frame SE(2) increments from frame ``i`` to the next ``k`` frames (~1 m each).

    Past the route's last frame the vessel is at rest: the increments are zero.
    """
    poses = np.asarray(poses, float)
    idx = np.minimum(np.arange(i, i + k + 1), len(poses) - 1)
    return increments_from_poses(poses[idx])


class UnknownRoute(DatasetFormatError, KeyError):
    """The dataset has no route of that id."""

    def __str__(self) -> str:  # a KeyError's str() would quote the message
        return str(self.args[0])


@dataclass(frozen=True)
class Episode:
    """One route of a dataset. With ``verify``, every file is checked against the checksum recorded at
    build time as it is read (episode.json against ``episode_sha256``, from the manifest; the rest
    against episode.json's), raising :class:`~rivervln.data.integrity.DatasetIntegrityError`."""

    root: Path
    route_id: str
    verify: bool = False
    episode_sha256: str | None = None
    split: str | None = None  # the manifest's split of the route (its episode file must not disagree)

    @property
    def dir(self) -> Path:
        return self.root / "routes" / self.route_id

    @cached_property
    def meta(self) -> dict:
        path = self.dir / EPISODE_FILE
        raw = read_bytes(path, "episode file")
        data = read_json(path, "episode file", check_bytes(raw, self.episode_sha256, path) if self.verify else raw)
        if not isinstance(data, dict) or data.get("format") != EPISODE_FORMAT or data.get("version") != FORMAT_VERSION:
            raise DatasetFormatError(f"{self.dir / 'episode.json'}: not a {EPISODE_FORMAT} v{FORMAT_VERSION} file")
        wrong = [k for k, kind in EPISODE_KEYS.items() if not isinstance(data.get(k), kind)]
        if wrong or not data["instructions"]:
            what = ", ".join(f"{k!r} ({EPISODE_KEYS[k].__name__})" for k in wrong) or "'instructions' (none)"
            raise DatasetFormatError(f"{path}: missing or malformed {what}; rebuild the route with "
                                     "`rivervln dataset build`")
        check_episode(path, data)
        if data.get("world") is not None:  # every reader of the episode, not only those that load its world
            inside(self.root, data["world"], f"{path}: world")
        wrong = identity_problems(data, self.dir, self.split, require=False)  # another route's file
        if wrong:
            raise DatasetFormatError(wrong[0])
        return data

    @cached_property
    def world(self) -> World:
        if self.meta.get("world") is None and (self.meta.get("source") or {}).get("kind") == "bag":
            raise DatasetFormatError(f"{self.dir}: an imported run (rivervln import-bag) has no world; what needs "
                                     "one (dataset show, online phases, closed-loop scenarios) cannot use it")
        path = inside(self.root, self.meta.get("world"), f"{self.dir / EPISODE_FILE}: world")
        if self.verify:
            check_bytes(read_bytes(path, "world file"), self.meta.get("world_sha256"), path)
        return load_world(path)

    @cached_property
    def reference_path(self) -> np.ndarray:
        """(N, 2) world m: the expert's reference path, the training targets' measure (finite)."""
        return finite_rows(self.meta["expert"].get("reference_path"), 2,
                           f"{self.dir / EPISODE_FILE}: expert.reference_path")

    @cached_property
    def expert_states(self) -> np.ndarray:
        """(N, 6) the recorded run's states (x m, y m, yaw rad, u m/s, v m/s, r rad/s; 20 Hz for a build's
        expert, the recording's rate otherwise), finite."""
        return finite_rows(self.meta["expert"].get("trajectory_20hz"), 6,
                           f"{self.dir / EPISODE_FILE}: expert.trajectory_20hz")

    @cached_property
    def route(self) -> Route:
        """The route (its file's, checked on load) on its world: its leaf and targets the world's."""
        where = self.dir / EPISODE_FILE
        if self.meta.get("route") is None:
            raise DatasetFormatError(f"{where}: no route (an imported run has none); what needs one (online "
                                     "phases, `eval language`, closed-loop scenarios) cannot use this route")
        route = Route.from_dict(self.meta["route"])
        try:
            route.check_world(self.world)
        except RouteFormatError as exc:
            raise DatasetFormatError(f"{where}: {exc}; rebuild the route") from None
        return route

    @cached_property
    def plans(self) -> list[PhasePlan]:
        plans = []
        for i, p in enumerate(self.meta["instructions"]):
            try:
                plans.append(PhasePlan.from_dict(p))
            except PlanFormatError as exc:
                raise DatasetFormatError(f"{self.dir / EPISODE_FILE}: instructions[{i}]: {exc}; rebuild the "
                                         "route") from None
        return plans

    @cached_property
    def frames(self) -> dict[str, np.ndarray]:
        path = self.dir / "frames.parquet"
        source = pa.BufferReader(self._checked(path) if self.verify else read_bytes(path, "frames table",
                                                                                     MAX_DATA_FILE_BYTES))
        try:
            table = pq.read_table(source)
        except FileNotFoundError:
            raise DatasetFormatError(f"{path}: missing frames table") from None
        except Exception as exc:  # pyarrow raises several kinds for a corrupt file
            raise DatasetFormatError(f"{path}: corrupt frames table ({exc})") from None
        missing = sorted(set(FRAME_COLUMNS) - set(table.column_names))
        if missing:
            raise DatasetFormatError(f"{path}: missing column(s) {missing}")
        check_schema(path, table.schema)
        cols = {name: table.column(name).to_numpy(zero_copy_only=False) for name in FRAME_COLUMNS}
        ids = None if self.meta.get("world") is None else {o.id for o in self.world.objects}  # an import has none
        check_frames(path, cols, self.plans, ids)
        return cols

    @property
    def n_frames(self) -> int:
        return len(self.frames["frame"])

    @cached_property
    def poses(self) -> np.ndarray:
        f = self.frames
        return np.stack([f["x"], f["y"], f["yaw"]], -1)

    def boxes(self, k: int) -> list[dict]:
        """Frame ``k``'s grounding boxes (``GroundingBox.to_dict()``'s), each with every key and its numbers
        finite (:func:`~rivervln.data.content.check_box`)."""
        where = f"{self.dir / 'frames.parquet'}: frame {k}'s boxes"
        try:
            boxes = json.loads(self.frames["boxes"][k])
        except (ValueError, TypeError, RecursionError) as exc:  # ValueError: JSONDecodeError, a 5,000-digit number
            raise DatasetFormatError(f"{where} are not JSON ({type(exc).__name__})") from None
        if not isinstance(boxes, list) or not all(isinstance(b, dict) for b in boxes):
            raise DatasetFormatError(f"{where} are not a list of objects")
        for i, b in enumerate(boxes):
            check_box(b, f"{where}: box {i}")
        return boxes

    @cached_property
    def active_boxes(self) -> np.ndarray:
        """(n_frames, 5) float32: the active target's normalised box and a visible flag (0 if none)."""
        out = np.zeros((self.n_frames, 5), np.float32)
        for k in range(self.n_frames):
            for b in self.boxes(k):
                if b.get("active"):
                    out[k] = (*b["box_norm"], 1.0)
        return out

    def image_path(self, k: int) -> Path:
        """The file of frame ``k``'s image: a name under the route's images/ that stays there (an
        absolute path, a ``..`` or a symlink out of it, or out of the dataset, is a
        :class:`DatasetFormatError`)."""
        where = f"{self.dir / 'frames.parquet'}: frame {k}'s image"
        return inside(self.dir / "images", str(self.frames["image"][k]), where)  # images/ itself: checked on load

    def image(self, k: int) -> np.ndarray:
        """Frame ``k``'s image as RGB: a regular file (a FIFO or a device is refused before it is opened)
        of at most ``MAX_IMAGE_PIXELS``, refused from its header before it is decoded."""
        path = self.image_path(k)
        data = self._checked(path) if self.verify else read_bytes(path, "image", MAX_DATA_FILE_BYTES)
        try:
            with Image.open(io.BytesIO(data)) as im:  # reads the header only
                check_image_size(*im.size, str(path))
                return np.asarray(im.convert("RGB"))
        except Image.DecompressionBombError:  # PIL's own bound, far above ours, raised by open
            raise DatasetFormatError(f"{path}: the image's header claims more than the {MAX_IMAGE_PIXELS:,} pixels "
                                     "(4096x3072) rivervln reads") from None
        except (OSError, ValueError) as exc:
            if isinstance(exc, DatasetFormatError):
                raise
            raise DatasetFormatError(f"{path}: corrupt image ({type(exc).__name__}: {exc})") from None

    def _checked(self, path: Path) -> bytes:
        """The bytes of a file of this route's folder, checked against episode.json's checksum."""
        files = self.meta.get("files")
        expected = files.get(path.relative_to(self.dir).as_posix()) if isinstance(files, dict) else None
        return check_bytes(read_bytes(path, "file", MAX_DATA_FILE_BYTES), expected, path)

    def targets(self, k: int) -> np.ndarray:
        """Frame ``k``'s six training targets: the clean expert's intent from the frame's pose
        (:class:`~rivervln.tasks.intent.ReferenceIntent` along the route's reference path), body-frame
        (dx m, dy m, dyaw rad). For a gust-disturbed or a learner's frame this is the correction back to
        the reference (DART, DAgger), never the trajectory's own future (:meth:`recorded_future`)."""
        return self.intent_targets[k]

    def recorded_future(self, k: int) -> np.ndarray:
        """The increments the recorded trajectory actually made from frame ``k`` (zero past its end)."""
        return future_increments(self.poses, k)

    @cached_property
    def phase_ages(self) -> np.ndarray:
        """(n_frames,) int: frames (one per metre) since the frame's true phase began (0 at its first)."""
        idx = np.asarray(self.frames["phase_index"])
        k = np.arange(len(idx))
        began = np.maximum.accumulate(np.where(np.r_[True, idx[1:] != idx[:-1]], k, 0))
        return (k - began).astype(np.int64)

    @cached_property
    def intent_targets(self) -> np.ndarray:
        """(n_frames, 6, 3) float32: :meth:`targets` of every frame, the progress along the reference
        carried from frame to frame so a reference that passes near itself is never confused."""
        try:
            intent = ReferenceIntent(self.reference_path, horizon=HORIZON)
        except ValueError as exc:  # fewer than two distinct points
            raise DatasetFormatError(f"{self.dir / EPISODE_FILE}: expert.reference_path: {exc}") from None
        out = np.empty((self.n_frames, HORIZON, 3), np.float32)
        u, v = self.frames["u"], self.frames["v"]
        drift = np.where(u > DRIFT_MIN_SPEED, np.arctan2(v, np.maximum(u, 1e-9)), 0.0)
        s = None
        for k, pose in enumerate(self.poses):
            out[k], s = intent.increments(pose, s, float(drift[k]))
        return out


class RiverVLNDataset:
    """A built dataset directory. Opening validates the manifest and that every listed route exists."""

    def __init__(self, root: str | Path, verify: bool = False):
        self.root = Path(root)
        self.verify = verify
        self.manifest = read_json(self.root / "dataset.json", "dataset manifest (is the build complete?)")
        if not isinstance(self.manifest, dict):
            raise DatasetFormatError(f"{self.root / 'dataset.json'}: expected a JSON object, got "
                                     f"{type(self.manifest).__name__}; rebuild with `rivervln dataset build`")
        if self.manifest.get("format") != FORMAT_NAME:
            raise DatasetFormatError(f"{self.root}: not a RiverVLN dataset (format {self.manifest.get('format')!r})")
        if self.manifest.get("version") != FORMAT_VERSION:
            raise DatasetFormatError(f"{self.root}: dataset format version {self.manifest.get('version')!r}; this "
                                     f"rivervln reads version {FORMAT_VERSION}. Rebuild with `rivervln dataset build`.")
        splits = self.manifest.get("splits")
        if not isinstance(splits, dict) or not all(isinstance(v, list) for v in splits.values()):
            raise DatasetFormatError(f"{self.root / 'dataset.json'}: 'splits' must map each split to a list of "
                                     "route ids; rebuild with `rivervln dataset build`")
        unknown = sorted(set(splits) - set(SPLITS))
        if unknown:
            raise DatasetFormatError(f"{self.root / 'dataset.json'}: unknown split(s) {unknown}; "
                                     f"splits are {list(SPLITS)}")
        inside(self.root, "routes", f"{self.root}: the routes folder")  # no link out of the dataset
        seen: dict[str, str] = {}
        for split in SPLITS:
            for rid in splits.get(split, []):
                if not isinstance(rid, str) or not ROUTE_ID.fullmatch(rid) or ".." in rid:
                    shown = repr(rid)[:60]
                    raise DatasetFormatError(f"{self.root / 'dataset.json'}: route id {shown} of split {split} is "
                                             "not a plain folder name (letters, digits, _ . -)")
                if rid in seen:
                    where = f"twice in split {split}" if seen[rid] == split else f"in splits {seen[rid]} and {split}"
                    raise DatasetFormatError(f"{self.root / 'dataset.json'}: route {rid} is listed {where}; a route "
                                             "belongs to one split once (statistics and training would count it twice)")
                seen[rid] = split
                folder = inside(self.root / "routes", rid, f"{self.root / 'dataset.json'}: route folder")
                for name in (EPISODE_FILE, "frames.parquet", "images"):  # none may be a link out of the dataset
                    inside(folder, name, f"{folder}: {name}")
                if not (folder / EPISODE_FILE).exists():
                    raise DatasetFormatError(f"{self.root}: route {rid} of split {split} is missing")
        self.splits = manifest_splits(self.manifest)  # route id -> split: the manifest is the authority

    def route_ids(self, split: str | None = None) -> list[str]:
        splits = self.manifest["splits"]
        if split is None:
            return [r for s in SPLITS for r in splits.get(s, [])]
        if split not in SPLITS:
            raise DatasetFormatError(f"unknown split {split!r}; splits are {list(SPLITS)}")
        return list(splits.get(split, []))

    def episode(self, route_id: str) -> Episode:
        if route_id not in self.route_ids():
            raise UnknownRoute(f"no route {route_id!r} in {self.root}; its routes are listed by "
                               f"`rivervln dataset stats {self.root}` (e.g. {self.route_ids()[:3]})")
        return self._episode(route_id)

    def episodes(self, split: str | None = None) -> list[Episode]:
        return [self._episode(r) for r in self.route_ids(split)]

    def _episode(self, route_id: str) -> Episode:
        recorded = self.manifest.get("episode_sha256")
        expected = recorded.get(route_id) if isinstance(recorded, dict) else None
        return Episode(self.root, route_id, self.verify, expected, self.splits[route_id])

