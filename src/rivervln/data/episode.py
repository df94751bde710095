"""Build one route episode: world, route, expert run, frames at ~1 m of travel, labels, images.

Everything is a pure function of the :class:`RouteSpec` (dataset seed, split, index): the same spec
always writes the same bytes.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from rivervln.data.finished_routes import record_finished
from rivervln.data.format import (
    EPISODE_FORMAT,
    FORMAT_VERSION,
    FRAME_COLUMNS,
    SPLITS,
    DatasetFormatError,
    jpeg_bytes,
    read_bytes,
)
from rivervln.data.integrity import DatasetIntegrityError, folder_checksums, sha256_file
from rivervln.geometry import increments_from_poses
from rivervln.sensors import Renderer
from rivervln.tasks import RouteRejected, drive_expert, sample_route
from rivervln.tasks.instructions import make_instructions
from rivervln.tasks.oracle import PhaseOracle
from rivervln.utils.atomic import write_json_atomic
from rivervln.utils.bounded_read import file_kind, read_bounded
from rivervln.vessel import Trajectory
from rivervln.world import World, sample_world, save_world
from rivervln.world.io import world_bytes

SAMPLE_SPACING = 1.0  # m of travel between frames
INSTRUCTIONS_PER_ROUTE = 4
ATTEMPTS_PER_WORLD = 6
WORLDS_PER_ROUTE = 8
SPLIT_CODES = {split: code for code, split in enumerate(SPLITS)}  # train 0, val 1, test-unseen 2: in route seeds


@dataclass(frozen=True)
class RouteSpec:
    """What one route of a dataset is: its id, split, task family, allowed world families, lexicon."""

    seed: int
    split: str
    index: int
    task: str
    families: tuple[str, ...]
    lexicon: str
    disturbance: float = 0.0  # strength of the expert's DART-style gusts (tasks.expert.Gusts)
    turn_side: str | None = None  # a Long route's instructed side at its fork (balanced per split)

    @property
    def route_id(self) -> str:
        return f"{self.split}_{self.index:04d}"


def sample_episode(spec: RouteSpec):
    """(world, route, expert run) for a spec: the first world/attempt whose expert succeeds."""
    code = SPLIT_CODES[spec.split]
    for w in range(WORLDS_PER_ROUTE):
        world_seed = int(np.random.default_rng([spec.seed, code, spec.index, w]).integers(1, 2**31 - 1))
        family = spec.families[int(np.random.default_rng([world_seed, 1]).integers(len(spec.families)))]
        world = sample_world(world_seed, family=family)
        for attempt in range(ATTEMPTS_PER_WORLD):
            rng = np.random.default_rng([spec.seed, code, spec.index, w, attempt])
            route = sample_route(world, spec.task, rng, spec.turn_side)
            if route is None:
                continue
            try:
                return world, route, drive_expert(world, route, rng, spec.disturbance)
            except RouteRejected:
                continue
    raise RouteRejected(f"no {spec.task} route found for {spec.route_id} in {WORLDS_PER_ROUTE} worlds")


def route_instructions(spec: RouteSpec, world: World, route) -> list:
    """The route's instructions and their phase plans (the same for the dataset and the closed loop)."""
    return make_instructions(world, route, INSTRUCTIONS_PER_ROUTE, np.random.default_rng([spec.seed, spec.index, 7]),
                             lexicon=spec.lexicon)


def frame_indices(positions: np.ndarray, spacing: float = SAMPLE_SPACING) -> np.ndarray:
    """Indices of the trajectory states nearest each ``spacing`` m of travel (the last state included)."""
    travel = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(positions, axis=0).T))])
    marks = np.arange(0.0, travel[-1] + 1e-9, spacing)
    idx = np.unique(np.clip(np.searchsorted(travel, marks), 0, len(travel) - 1))
    if idx[-1] != len(travel) - 1:
        idx = np.append(idx, len(travel) - 1)
    return idx


def built_route_meta(folder: Path) -> dict:
    """A finished route's episode.json (a resumed build or DAgger round reuses its summary), read
    bounded: a file over the JSON cap, not a regular file, not JSON or without a ``summary`` object is a
    :class:`DatasetFormatError` naming it (delete the route's folder to build it again)."""
    path = Path(folder) / "episode.json"
    hint = f"; delete {folder} to build the route again"
    try:
        meta = json.loads(read_bytes(path, "route's episode.json").decode("utf-8"))
    except DatasetFormatError as e:  # not a regular file, over the JSON cap, unreadable
        raise DatasetFormatError(f"{e}{hint}") from None
    except (ValueError, RecursionError) as e:
        raise DatasetFormatError(f"{path} cannot be read as JSON ({type(e).__name__}){hint}") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("summary"), dict):
        raise DatasetFormatError(f"{path} holds no summary object{hint}")
    return meta


def build_route(spec: RouteSpec, renderer: Renderer, root: Path) -> dict:
    """Build ``spec`` under ``root/.partial`` and move it into ``root/routes`` when complete."""
    final = root / "routes" / spec.route_id
    if final.exists():
        return built_route_meta(final)["summary"]
    world, route, run = sample_episode(spec)
    appearance = int(np.random.default_rng([spec.seed, spec.index, 9]).integers(2**31 - 1))
    return write_route(root, spec.route_id, asdict(spec), world, route, route_instructions(spec, world, route),
                       run.trajectory, run.path, run.current_speed, appearance, renderer,
                       {"kind": "expert", "disturbance": spec.disturbance})


def write_route(root: Path, route_id: str, spec: dict, world: World, route, plans: list, trajectory: Trajectory,
                reference_path: np.ndarray, current_speed: float, appearance_seed: int, renderer: Renderer,
                source: dict) -> dict:
    """Write one route directory from a driven ``trajectory`` (states at 10-20 Hz, vessel.STATE_COLUMNS): its
    frames every metre rendered with appearance ``appearance_seed`` and labelled by the phase oracle, the
    reference path the training targets are measured against, and where the run came from (``source``:
    the expert, a gust-disturbed expert, or a DAgger rollout). Built under ``root/.partial``, then renamed."""
    final = root / "routes" / route_id
    world_file = root / "worlds" / f"world_{world.seed}.json"
    _keep_world(world, world_file)
    work = root / ".partial" / route_id
    if work.is_symlink() or work.is_file():  # a link or a file where an interrupted build's folder would be:
        work.unlink()  # remove it, never what it points to
    elif work.exists():
        shutil.rmtree(work)
    (work / "images").mkdir(parents=True)
    renderer.load_world(world)
    renderer.randomize(appearance_seed)
    states = trajectory.states
    table, n_boxes = _frames(world, route, states, plans[0], renderer, work / "images")
    pq.write_table(table, work / "frames.parquet", compression="zstd")
    summary = {
        "route_id": route_id, "split": spec["split"], "task": spec["task"], "world_seed": world.seed,
        "family": world.family, "frames": table.num_rows, "instructions": len(plans),
        "length_m": float(trajectory.distance_travelled()), "phases": len(plans[0].phases),
        "phase_names": plans[0].names, "boxes": n_boxes, "duration_s": float(states[-1, 8] - states[0, 8]),
    }
    episode = {
        "format": EPISODE_FORMAT, "version": FORMAT_VERSION, "spec": spec, "source": source,
        "world": f"worlds/world_{world.seed}.json", "route": route.to_dict(),
        "instructions": [p.to_dict() for p in plans], "expert": {
            "current_speed": current_speed, "reference_path": np.round(reference_path, 4).tolist(),
            "trajectory_20hz": np.round(states[:, :6], 5).tolist()},  # (the name of format v1; a rollout keeps 10 Hz)
        "summary": summary, "files": folder_checksums(work), "world_sha256": sha256_file(world_file),
    }
    write_json_atomic(work / "episode.json", episode)
    record_finished(root, route_id, work / "episode.json")  # before the rename: a finished route is vouched for
    final.parent.mkdir(parents=True, exist_ok=True)
    work.rename(final)
    return summary


def _keep_world(world: World, path: Path) -> None:
    """Write ``world`` at ``path``, or keep the file there where it holds this very world (an earlier
    route's); a file of other content is no world this build made: :class:`DatasetIntegrityError`, and
    the route is not built on it."""
    if not (path.exists() or path.is_symlink()):
        save_world(world, path)
        return
    mode = os.lstat(path).st_mode
    if stat.S_ISREG(mode):  # read only then: a FIFO there blocked the build for ever
        try:
            same = read_bounded(path, DatasetIntegrityError, "world file") == world_bytes(world)
        except (OSError, DatasetFormatError):
            same = False
        what = "" if same else f"is not world {world.seed} as the generator makes it"
    else:
        what = f"is {file_kind(mode)}, not a regular file, so not world {world.seed} as the generator makes it"
    if what:
        raise DatasetIntegrityError(f"{path} {what} (a build names its worlds so); a build neither overwrites it nor "
                                    "builds routes on it: delete or move it, or build into a new --out")


def _frames(world: World, route, states: np.ndarray, plan, renderer: Renderer, image_dir: Path) -> tuple[pa.Table, int]:
    idx = frame_indices(states[:, :2])
    picked = states[idx]
    poses = picked[:, :3]
    inc = np.concatenate([np.zeros((1, 3)), increments_from_poses(poses)])
    travel = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poses[:, :2], axis=0).T))])
    oracle = PhaseOracle(world, route, plan)
    area = renderer.camera.width * renderer.camera.height
    cols: dict[str, list] = {name: [] for name in FRAME_COLUMNS}
    n_boxes = 0
    for k, state in enumerate(picked):
        frame = renderer.render(state[:3])
        phase_index = oracle.update(state[:2], frame.boxes, area)
        target = oracle.target_id
        boxes = [b.to_dict() | ({"active": True} if b.object_id == target else {}) for b in frame.boxes]
        n_boxes += len(boxes)
        name = f"{k:05d}.jpg"
        (image_dir / name).write_bytes(jpeg_bytes(frame.rgb))
        row = {"frame": k, "t": float(state[8] - states[0, 8]), "travel": float(travel[k]),
               "x": float(state[0]), "y": float(state[1]), "yaw": float(state[2]), "u": float(state[3]),
               "v": float(state[4]), "r": float(state[5]), "dx": float(inc[k, 0]), "dy": float(inc[k, 1]),
               "dyaw": float(inc[k, 2]), "phase_index": phase_index, "phase": plan.phases[phase_index].phase,
               "target_id": -1 if target is None else int(target), "boxes": json.dumps(boxes, sort_keys=True),
               "image": name}
        for key, value in row.items():
            cols[key].append(value)
    schema = pa.schema([(name, getattr(pa, kind)()) for name, (kind, _) in FRAME_COLUMNS.items()])
    return pa.table(cols, schema=schema), n_boxes
