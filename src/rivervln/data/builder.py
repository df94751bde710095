"""``rivervln dataset build``: plan the routes of a scale, build them in parallel, resumably.

Splits: Train and Val draw worlds from the urban and rural families and use the training lexicon;
Test-Unseen uses worlds of the held-out industrial family and the held-out instruction lexicon.
Task families cycle through the six (Test-Unseen leans on the left/right bridge-opening tasks, as
the paper's unseen closed-loop study does). Routes are independent pure functions of their spec, so
the pool's order does not matter; finished routes are skipped on a re-run, and the manifest is
written last.
"""

from __future__ import annotations

import json
import numbers
import shutil
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from tqdm import tqdm

from rivervln.data.episode import RouteSpec, build_route
from rivervln.data.finished_routes import PARTIAL, check_finished_routes, clear_finished
from rivervln.data.format import FORMAT_NAME, FORMAT_VERSION, SPLITS
from rivervln.data.integrity import manifest_checksums, recorded_checksums
from rivervln.errors import ConfigError
from rivervln.tasks import TASK_FAMILIES
from rivervln.tasks.splits import TEST_UNSEEN, TRAIN, VAL
from rivervln.utils.atomic import write_json_atomic
from rivervln.utils.bounded_read import read_bounded
from rivervln.utils.folder_lock import exclusive_folder
from rivervln.utils.parallel import map_jobs, worker_local

TINY_SCALE, SMALL_SCALE, PAPER_SCALE = "tiny", "small", "paper"  # the scales' names (one home: here)
SCALES: dict[str, dict[str, int]] = {  # scale -> split -> routes
    TINY_SCALE: {TRAIN: 3, VAL: 1, TEST_UNSEEN: 1},
    SMALL_SCALE: {TRAIN: 30, VAL: 6, TEST_UNSEEN: 4},
    PAPER_SCALE: {TRAIN: 201, VAL: 36, TEST_UNSEEN: 23},  # the paper's Table "Statistics"
}
SEEN_FAMILIES = ("urban", "rural")
MAX_SEED = 2**32 - 1  # the largest seed numpy, torch and the planner take
UNSEEN_FAMILIES = ("industrial",)
UNSEEN_TASKS = ("left", "right", "left", "right", "bridge", "long", "l-turn", "r-turn")


TRAIN_DISTURBANCE = 1.0  # the train split's expert runs with DART-style gusts; val and test do not


def plan_routes(scale: str, seed: int = 0) -> list[RouteSpec]:
    if scale not in SCALES:
        raise ConfigError(f"unknown dataset scale {scale!r}; choose one of {list(SCALES)}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"a dataset seed is a whole number from 0 to 2**32 - 1 (what numpy and torch take); "
                          f"got {seed!r:.40}")
    specs = []
    for split in SPLITS:
        unseen = split == TEST_UNSEEN
        tasks = UNSEEN_TASKS if unseen else TASK_FAMILIES
        names = [tasks[i % len(tasks)] for i in range(SCALES[scale][split])]
        sides = iter(long_turn_sides(names))
        for i, task in enumerate(names):
            specs.append(RouteSpec(seed, split, i, task, UNSEEN_FAMILIES if unseen else SEEN_FAMILIES,
                                   TEST_UNSEEN if unseen else TRAIN,  # the lexicon, named after its split
                                   TRAIN_DISTURBANCE if split == TRAIN else 0.0,
                                   next(sides) if task == "long" else None))
    return specs


def long_turn_sides(tasks: list[str]) -> list[str]:
    """The turn side of each Long route of a split, in order, so that left and right turns (the turn
    tasks' and the Long routes') are as balanced as the split's size allows: the Long routes fill the
    shorter side first, then alternate."""
    count = {"left": tasks.count("l-turn"), "right": tasks.count("r-turn")}
    out = []
    for _ in range(tasks.count("long")):
        side = "left" if count["left"] <= count["right"] else "right"
        count[side] += 1
        out.append(side)
    return out


def _work(spec_root: tuple[RouteSpec, str]) -> dict:
    """Build one route in a worker process (one renderer per process, made on first use)."""
    from rivervln.sensors import CameraModel, Renderer

    renderer = worker_local("dataset renderer", lambda: Renderer(CameraModel.network()))
    spec, root = spec_root
    return build_route(spec, renderer, Path(root))


BUILD_FOLDERS = ("routes", "worlds", ".partial")  # what a build makes under --out


def build_dataset(out: str | Path, scale: str = TINY_SCALE, seed: int = 0, workers: int = 1, executor: str = "local",
                  progress: bool = True, limit: int | None = None,
                  on_route: Callable[[dict], None] | None = None, ray_address: str | None = None) -> dict:
    """Build (or resume) a dataset at ``out``; returns the manifest. ``limit`` stops after that many new
    routes (for tests of resuming); ``on_route`` is called with each finished route's summary;
    ``ray_address``: build on that Ray cluster (``executor="ray"``; ``out`` on a filesystem every node sees)."""
    root = Path(out)
    for name in BUILD_FOLDERS:
        if (root / name).is_symlink():  # followed, a build would write (and clear .partial) outside --out
            raise ConfigError(f"{root / name} is a link, but the build keeps its {name} there and never writes "
                              "outside --out; remove the link or choose another --out")
        if (root / name).exists() and not (root / name).is_dir():
            raise ConfigError(f"{root / name} is a file, but the build keeps its {name} there; move it away "
                              "or choose another --out")
    if root.exists() and not root.is_dir():
        raise ConfigError(f"{root} is a file; --out must be a folder (new, or a build of the same scale and seed)")
    with exclusive_folder(root, "dataset build"):
        return _build(root, scale, seed, workers, executor, progress, limit, on_route, ray_address)


def _build(root: Path, scale: str, seed: int, workers: int, executor: str, progress: bool, limit: int | None,
           on_route, ray_address: str | None) -> dict:
    specs = plan_routes(scale, seed)
    _check_same_build(root, specs, scale, seed)
    check_finished_routes(root, [s.route_id for s in specs], recorded_checksums(root / "dataset.json"))
    todo = [s for s in specs if not (root / "routes" / s.route_id / "episode.json").exists()]
    if limit is not None:
        todo = todo[:limit]
    jobs = [(s, str(root)) for s in todo]
    # map_jobs refuses an unknown executor before the bar shows
    results = map_jobs(_work, jobs, workers, executor, ray_address=ray_address)
    bar = tqdm(total=len(specs), initial=len(specs) - len(todo), unit="route", disable=not progress,
               desc=f"building {scale}")
    for summary in results:
        bar.update(1)
        if on_route is not None:
            on_route(summary)
    bar.close()
    missing = [s.route_id for s in specs if not (root / "routes" / s.route_id / "episode.json").exists()]
    if missing:
        return {"complete": False, "missing": missing}
    manifest = {
        "format": FORMAT_NAME, "version": FORMAT_VERSION, "scale": scale, "seed": seed,
        "splits": {split: [s.route_id for s in specs if s.split == split] for split in SPLITS},
        "specs": [asdict(s) for s in specs], "complete": True,
        "episode_sha256": manifest_checksums(root, [s.route_id for s in specs]),
    }
    write_json_atomic(root / "dataset.json", manifest)
    _clear_partial(root, [s.route_id for s in specs])  # after the manifest: it vouches for the routes now
    return manifest


def _clear_partial(root: Path, route_ids: list[str]) -> None:
    """Remove what the builder left under ``root/.partial`` (its routes' work folders and its records of
    finished routes), and the folder itself only if nothing else is in it."""
    partial = root / PARTIAL
    for rid in route_ids:
        shutil.rmtree(partial / rid, ignore_errors=True)
    clear_finished(root, route_ids)
    try:
        partial.rmdir()
    except OSError:
        pass  # absent, or holding someone else's files: leave them


def _check_same_build(root: Path, specs: list[RouteSpec], scale: str, seed: int) -> None:
    """Refuse to resume into ``root`` when what is there is another build (another scale or seed): its
    finished routes would be kept under this build's manifest, mislabelled."""
    redo = f"build into a new --out, or delete {root} to start over"
    manifest = root / "dataset.json"
    if manifest.exists():
        try:
            saved = json.loads(read_bounded(manifest, ConfigError, "dataset manifest"))
        except (OSError, ValueError, RecursionError):
            saved = None
        if not isinstance(saved, dict) or saved.get("format") != FORMAT_NAME:
            raise ConfigError(f"{manifest} is not a rivervln dataset manifest (a build would overwrite it); "
                              f"move it away, or {redo}")
        if (saved.get("scale"), saved.get("seed")) != (scale, seed):
            raise ConfigError(f"{root} holds a {saved.get('scale')!r} build of seed {saved.get('seed')}, not "
                              f"{scale!r} of seed {seed}; {redo}")
    planned = {s.route_id: json.loads(json.dumps(asdict(s))) for s in specs}
    routes = root / "routes"
    for episode in sorted(routes.glob("*/episode.json")) if routes.is_dir() else []:
        rid = episode.parent.name
        if rid not in planned:
            raise ConfigError(f"{root} holds route {rid}, which a {scale!r} build of seed {seed} does not plan; {redo}")
        try:
            spec = json.loads(read_bounded(episode, ConfigError, "episode file")).get("spec")
        except (OSError, ValueError, AttributeError, RecursionError):
            continue  # unreadable: the loader names it; the route is not this check's to judge
        if spec != planned[rid]:
            known = spec if isinstance(spec, dict) else {}
            differs = ", ".join(k for k in planned[rid] if known.get(k) != planned[rid][k]) or "spec"
            raise ConfigError(f"{root} holds route {rid} from another build (its {differs} differs from this "
                              f"{scale!r} build of seed {seed}); {redo}")
