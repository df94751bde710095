"""Checksums of a dataset's files, and the check that every file is the one the builder wrote.

A route's ``episode.json`` records the SHA-256 of each file of its folder (``files``: frames.parquet and
every image) and of the world file it names (``world_sha256``); the manifest records the SHA-256 of each
route's ``episode.json`` (``episode_sha256``). :func:`verify_dataset` (``rivervln dataset verify DIR``)
checks all of them; ``RiverVLNDataset(DIR, verify=True)`` checks each file as it is read.
"""

from __future__ import annotations

import json
import os
import stat
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from rivervln.data.format import DatasetFormatError, inside
from rivervln.utils.bounded_read import MAX_DATA_FILE_BYTES, file_kind, read_bounded
from rivervln.utils.checksums import sha256_bytes, sha256_file

EPISODE_FILE = "episode.json"
FRAMES_FILE = "frames.parquet"
MAX_SHOWN = 20  # problems quoted in an error message


class DatasetIntegrityError(DatasetFormatError):
    """A dataset file differs from the checksum recorded when it was built (or none was recorded)."""


@dataclass
class RouteEntries:
    """What a route folder holds (POSIX paths relative to it, its episode.json left out): its regular files,
    its folders, and every other entry (a link, a FIFO, a device, a socket) with what it is."""

    files: list[str] = field(default_factory=list)
    folders: list[str] = field(default_factory=list)
    others: dict[str, str] = field(default_factory=dict)


def route_entries(folder: Path) -> RouteEntries:
    """Every entry under the route ``folder``, links never followed, nothing opened but its folders (one that
    cannot be listed is an entry of what it is)."""
    found = RouteEntries()
    stack = [Path(folder)]
    while stack:
        here = stack.pop()
        try:
            with os.scandir(here) as listing:
                entries = [(entry.name, entry.stat(follow_symlinks=False).st_mode) for entry in listing]
        except OSError as exc:  # no permission, or removed while listed: named, not a traceback
            found.others[here.relative_to(folder).as_posix()] = f"a folder that cannot be listed ({exc.strerror})"
            continue
        for entry, mode in entries:
            name = (here / entry).relative_to(folder).as_posix()
            if stat.S_ISDIR(mode):
                found.folders.append(name)
                stack.append(here / entry)
            elif stat.S_ISREG(mode):
                if name != EPISODE_FILE:
                    found.files.append(name)
            else:
                found.others[name] = file_kind(mode)
    found.files.sort()
    found.folders.sort()
    return found


def route_files(folder: Path) -> list[str]:
    """Every regular file under a route ``folder`` (no link) but its episode.json, as sorted POSIX paths
    relative to it."""
    return route_entries(folder).files


def folder_checksums(folder: Path) -> dict[str, str]:
    """SHA-256 of every file of a route ``folder`` but its episode.json, by POSIX path relative to it."""
    return {name: sha256_file(folder / name) for name in route_files(folder)}


def check_bytes(data: bytes, expected: str | None, path: Path) -> bytes:
    """``data`` if its SHA-256 is ``expected``; raise :class:`DatasetIntegrityError` otherwise."""
    if expected is None:
        raise DatasetIntegrityError(f"{path}: no checksum recorded (built before checksums); rebuild the dataset "
                                    "with `rivervln dataset build` to verify it")
    if sha256_bytes(data) != expected:
        raise DatasetIntegrityError(f"{path}: contents differ from the checksum recorded at build time "
                                    "(the file was changed or damaged); rebuild this route")
    return data


@dataclass
class IntegrityReport:
    """What :func:`verify_dataset` checked and what it found wrong (one line per problem)."""

    routes: int = 0
    files: int = 0
    worlds: int = 0
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def summary(self) -> str:
        head = f"{self.routes} routes, {self.files} files, {self.worlds} worlds checked"
        if self.ok:
            return f"{head}: every checksum matches"
        shown = "\n".join(f"  {p}" for p in self.problems[:MAX_SHOWN])
        more = f"\n  ... and {len(self.problems) - MAX_SHOWN} more" if len(self.problems) > MAX_SHOWN else ""
        return f"{head}: {len(self.problems)} problem(s)\n{shown}{more}"


def identity_problems(meta: dict, folder: Path, split: str | None, require: bool = True) -> list[str]:
    """How route folder ``folder``'s episode file (``meta``) is not the route the manifest names there: its
    recorded route id (``summary.route_id``) is not the folder's name, or its split (``spec.split``,
    ``summary.split``) is not ``split``, the manifest's (None: not checked). With ``require``, recording
    no route id or no split is a problem too (what a build, a DAgger round and an import record)."""
    spec = meta.get("spec") if isinstance(meta.get("spec"), dict) else {}
    summary = meta.get("summary") if isinstance(meta.get("summary"), dict) else {}
    rid = summary.get("route_id")
    splits = {str(s)[:60] for s in (spec.get("split"), summary.get("split")) if s is not None}
    where = f"{folder}: its {EPISODE_FILE}"
    wrong_id = rid is not None and rid != folder.name
    wrong_split = split is not None and bool(splits - {split})
    problems = []
    if wrong_id or wrong_split:
        said = f" is route {str(rid)[:60]}" if wrong_id else " is"
        if wrong_split:
            said += f" of split {' and '.join(sorted(splits - {split}))}, the manifest lists it in split {split}"
        problems.append(f"{where}{said}: the folder is not the route the manifest names (moved, swapped or edited); "
                        "rebuild the dataset, or put the route back in its own folder")
    if require and rid is None:
        problems.append(f"{where} records no route id (summary.route_id); rebuild this route")
    if require and not splits:
        problems.append(f"{where} records no split (spec.split, summary.split); rebuild this route")
    return problems


def manifest_splits(manifest: dict) -> dict[str, str]:
    """Route id -> its split, as the manifest lists them (the authority on splits)."""
    splits = manifest.get("splits") if isinstance(manifest.get("splits"), dict) else {}
    return {rid: split for split, ids in splits.items() if isinstance(ids, list) for rid in ids
            if isinstance(rid, str)}


def verify_dataset(dataset, progress: Iterable | None = None) -> IntegrityReport:
    """Check every route of ``dataset`` (a :class:`~rivervln.data.loader.RiverVLNDataset`): its
    episode.json against the manifest (its checksum, and that it is the route and split the manifest
    names there), its files and its world against episode.json, and no file in its folder that the
    build did not record. ``progress`` wraps the route ids (a tqdm, say)."""
    report = IntegrityReport()
    recorded = dataset.manifest.get("episode_sha256")
    if not isinstance(recorded, dict):
        report.problems.append(f"{dataset.root / 'dataset.json'}: no episode checksums recorded (built before "
                               "checksums); rebuild with `rivervln dataset build`")
        recorded = {}
    worlds: dict[str, str | None] = {}
    splits = manifest_splits(dataset.manifest)
    for rid in progress if progress is not None else dataset.route_ids():
        report.routes += 1
        problems, files = route_problems(dataset.root, rid, recorded.get(rid), worlds, splits.get(rid))
        report.problems.extend(problems)
        report.files += files
    report.problems.extend(_unlisted(dataset.root, recorded, set(splits)))
    report.worlds = len(worlds)
    return report


def _unlisted(root: Path, recorded: dict, listed: set[str]) -> list[str]:
    """What the dataset holds that no split of its manifest lists: entries of ``routes/`` and
    ``episode_sha256`` entries (so that a split emptied by hand does not leave its routes out of the check)."""
    routes = Path(root) / "routes"
    on_disk = sorted(p.name for p in routes.iterdir()) if routes.is_dir() and not routes.is_symlink() else []
    problems = [f"{routes / name}: {_entry_kind(routes / name)}no split of dataset.json lists (not checked); list "
                "it in a split or remove it" for name in on_disk if name not in listed]
    problems += [f"{Path(root) / 'dataset.json'}: episode_sha256 records {rid!r}, a route no split lists"
                 for rid in sorted(map(str, recorded)) if rid not in listed]
    return problems


def _entry_kind(path: Path) -> str:
    """How :func:`_unlisted` names an entry of ``routes/``: a route folder, or what else it is."""
    mode = os.lstat(path).st_mode
    return "a route folder " if stat.S_ISDIR(mode) else f"{file_kind(mode)}, not a route folder, that "


def route_problems(root: Path, rid: str, episode_sha256: str | None = None,
                   worlds: dict[str, str | None] | None = None, split: str | None = None,
                   vouched_by: str = "dataset.json") -> tuple[list[str], int]:
    """What is wrong with route ``rid`` of the dataset at ``root``, one line per problem, and how many of
    its recorded files were checked: its episode.json against ``episode_sha256`` (the manifest's, where
    there is one) and against its folder and ``split`` (:func:`identity_problems`), its files and its
    world against episode.json's checksums, no file it did not record, and whole (:func:`_completeness`).
    ``worlds`` (world path -> checksum) keeps the worlds already checked, so that each is read once;
    ``vouched_by`` names where ``episode_sha256`` comes from."""
    worlds = {} if worlds is None else worlds
    folder = Path(root) / "routes" / rid
    episode_path = folder / EPISODE_FILE
    try:
        raw = read_bounded(episode_path, DatasetFormatError, "episode file")
    except OSError as exc:
        return [f"{episode_path}: cannot be read ({exc.strerror or exc})"], 0
    except DatasetFormatError as exc:  # not a regular file, or over the size cap
        return [str(exc)], 0
    problems = []
    if episode_sha256 is not None and sha256_bytes(raw) != episode_sha256:
        problems.append(f"{episode_path}: differs from the checksum in {vouched_by}")
    try:
        meta = json.loads(raw)
    except (ValueError, RecursionError):  # ValueError: JSONDecodeError, bad UTF-8, a 5,000-digit number
        return [*problems, f"{episode_path}: not valid JSON (or nested too deeply)"], 0
    if isinstance(meta, dict):
        problems.extend(identity_problems(meta, folder, split))
    files = meta.get("files") if isinstance(meta, dict) else None
    if not isinstance(files, dict):
        return [*problems, f"{episode_path}: no file checksums recorded (built before checksums)"], 0
    entries = route_entries(folder)
    on_disk = set(entries.files)
    problems.extend(_completeness(folder, meta, files, on_disk))
    problems.extend(_unrecorded(folder, entries, set(map(str, files))))
    for name, expected in sorted(files.items()):
        path = folder / str(name)
        if name in entries.others:  # the listing's regular files only are opened: never a FIFO, never a link
            problems.append(f"{path}: is {entries.others[name]}, not a regular file (the build wrote one there)")
        elif name not in on_disk:
            problems.append(f"{path}: missing")
        elif sha256_file(path) != expected:
            problems.append(f"{path}: contents differ from the recorded checksum")
    world = meta.get("world")
    if isinstance(world, str) and world not in worlds:
        worlds[world] = meta.get("world_sha256")
        try:
            path = inside(Path(root), world, f"{episode_path}: world")
        except DatasetFormatError as exc:
            return [*problems, str(exc)], len(files)
        problem = _world_problem(path, worlds[world], episode_path)
        if problem:
            problems.append(problem)
    return problems, len(files)


def _unrecorded(folder: Path, entries: RouteEntries, recorded: set[str]) -> list[str]:
    """Each entry of a route folder that is no file the build recorded: an unrecorded file, a link, a FIFO,
    a device or a socket, and a folder holding none of the recorded files (an empty one too)."""
    problems = [f"{folder / name}: not written by the build (no checksum recorded)"
                for name in entries.files if name not in recorded]
    problems += [f"{folder / name}: is {kind}, not a regular file, and not written by the build (no checksum "
                 "recorded); remove it" for name, kind in sorted(entries.others.items()) if name not in recorded]
    holding = {parent.as_posix() for name in recorded for parent in Path(name).parents}
    problems += [f"{folder / name}: a folder holding no file the build recorded (not written by the build); "
                 "remove it" for name in entries.folders if name not in holding]
    return problems


def _world_problem(path: Path, expected: str | None, episode_path: Path) -> str | None:
    """What is wrong with the world file ``path`` that ``episode_path`` records by checksum ``expected``."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return f"{path}: missing world file"
    except OSError as exc:
        return f"{path}: the world file cannot be read ({exc.strerror or exc})"
    if not stat.S_ISREG(mode):
        return f"{path}: the world file is {file_kind(mode)}, not a regular file"
    if expected is None or sha256_file(path) != expected:
        return f"{path}: differs from the checksum in {episode_path}"
    return None


def recorded_checksums(manifest: Path) -> dict:
    """The manifest's ``episode_sha256`` (route id -> SHA-256 of its episode.json); {} where there is none
    yet (a build writes its manifest last) or it cannot be read (the build names that itself)."""
    try:
        recorded = json.loads(read_bounded(manifest, DatasetFormatError, "dataset manifest")).get("episode_sha256")
    except (OSError, ValueError, AttributeError, RecursionError):
        return {}
    return recorded if isinstance(recorded, dict) else {}


def _completeness(folder: Path, meta: dict, files: dict, on_disk: set[str]) -> list[str]:
    """What a route folder lacks of what its own records say it has: the frame table, a row per frame
    of the episode's summary, and every image the frame table names among the recorded files (the
    checksums alone only vouch for the files that were there when they were taken). The frame table is
    read only where it is a regular file (``on_disk``); otherwise the caller names what it is."""
    if FRAMES_FILE not in files:
        return [f"{folder / FRAMES_FILE}: not recorded (the route is incomplete); rebuild this route"]
    if FRAMES_FILE not in on_disk:
        return []
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq

        raw = read_bounded(folder / FRAMES_FILE, DatasetFormatError, "frames table", MAX_DATA_FILE_BYTES)
        table = pq.read_table(pa.BufferReader(raw), columns=["image"])
    except Exception as exc:  # noqa: BLE001 - any unreadable table is a problem to report, not to raise
        return [f"{folder / FRAMES_FILE}: unreadable ({type(exc).__name__}); rebuild this route"]
    problems = []
    summary = meta.get("summary") if isinstance(meta.get("summary"), dict) else {}
    if isinstance(summary.get("frames"), int) and summary["frames"] != table.num_rows:
        problems.append(f"{folder / FRAMES_FILE}: {table.num_rows} frames, the episode records {summary['frames']}")
    absent = [name for name in table.column("image").to_pylist() if f"images/{name}" not in files]
    if absent:
        problems.append(f"{folder / 'images'}: {len(absent)} of the frame table's {table.num_rows} images were not "
                        f"recorded by the build (first: {absent[0]}); the route is incomplete, rebuild it")
    return problems


def manifest_checksums(root: Path, route_ids: Iterable[str]) -> dict[str, str]:
    """``{route id: SHA-256 of its episode.json}`` for the manifest."""
    return {rid: sha256_file(root / "routes" / rid / EPISODE_FILE) for rid in sorted(route_ids)}
