"""Which route folders a resumed build (or DAgger round) may take as finished: those it can prove are a
build's own output, unchanged since.

A route's own checksums (its episode.json's ``files`` and ``world_sha256``) vouch for its files, but
nothing inside the folder vouches for episode.json itself: an instruction edited there, with every file
left as it was, passed. So each route's episode.json is vouched for from outside the folder: by the
manifest's ``episode_sha256`` once the build is complete, and before that by the record the build
writes as it finishes the route, ``.partial/.finished/<route id>.json`` (the SHA-256 of its episode.json,
written before the work folder is renamed into ``routes/``, so that a build killed between the two
leaves a record of a route that is not there, never a finished route without one). The records go when
the build's manifest is written; a finished build writes exactly what it wrote before.
"""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Iterable
from pathlib import Path

from rivervln.data.format import DatasetFormatError
from rivervln.data.integrity import EPISODE_FILE, DatasetIntegrityError, route_problems
from rivervln.utils.atomic import write_json_atomic
from rivervln.utils.bounded_read import file_kind, read_bounded
from rivervln.utils.checksums import sha256_file

PARTIAL = ".partial"  # a build's work folders (``.partial/<route id>``), and its records of finished routes
FINISHED = ".finished"  # under PARTIAL: no route id starts with a dot, so no work folder is named so
MAX_RECORD_BYTES = 4096
SHA256 = re.compile(r"[0-9a-f]{64}")


def record_path(root: Path, route_id: str) -> Path:
    return Path(root) / PARTIAL / FINISHED / f"{route_id}.json"


def record_finished(root: Path, route_id: str, episode: Path) -> None:
    """Record the SHA-256 of route ``route_id``'s finished ``episode`` (its episode.json, still in its work
    folder): call before the work folder is renamed into ``routes/``. A link or a file where the records'
    folder goes is removed, never followed."""
    folder = record_path(root, route_id).parent
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        folder.unlink()
    folder.mkdir(parents=True, exist_ok=True)
    write_json_atomic(record_path(root, route_id), {"route_id": route_id, "episode_sha256": sha256_file(episode)})


def finished_record(root: Path, route_id: str) -> str | None:
    """The SHA-256 of route ``route_id``'s episode.json as the build recorded it when it finished the route;
    None where there is no such record (or what is there is none: a link, not a regular file, not the
    record of this route)."""
    path = record_path(root, route_id)
    if path.is_symlink() or path.parent.is_symlink():
        return None
    try:
        data = json.loads(read_bounded(path, DatasetFormatError, "record of a finished route", MAX_RECORD_BYTES))
    except (OSError, ValueError, RecursionError):  # absent, not a regular file, too large, not JSON
        return None
    ok = isinstance(data, dict) and data.get("route_id") == route_id and isinstance(data.get("episode_sha256"), str)
    return data["episode_sha256"] if ok and SHA256.fullmatch(data["episode_sha256"]) else None


def clear_finished(root: Path, route_ids: Iterable[str]) -> None:
    """Remove the records of ``route_ids`` (once the manifest vouches for the routes), and their folder
    where nothing else is in it."""
    folder = Path(root) / PARTIAL / FINISHED
    if folder.is_symlink() or not folder.is_dir():
        return
    for rid in route_ids:
        path = record_path(root, rid)
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    try:
        folder.rmdir()
    except OSError:
        pass  # holding someone else's files: leave them


def check_finished_routes(root: Path, route_ids: Iterable[str], recorded: dict | None = None) -> None:
    """Refuse (:class:`DatasetIntegrityError`, naming the folder) to resume into ``root`` when a route folder
    a resume would skip (or build over) is not one a build finished, unchanged since: a folder without its
    episode.json, a link, a file, a folder whose episode.json no build vouches for (its record of the
    finished route, else ``recorded``, the manifest's ``episode_sha256``) or differs from it, or whose
    files or world differ from the checksums in it, or that holds what it does not record. A resume that
    took such a folder as finished would list, with fresh checksums, a route no build made; and a build
    never overwrites it."""
    recorded = recorded or {}
    worlds: dict[str, str | None] = {}
    for rid in route_ids:
        folder = Path(root) / "routes" / rid
        if not (folder.exists() or folder.is_symlink()):
            continue
        episode = folder / EPISODE_FILE
        own = finished_record(root, rid)
        expected = own or recorded.get(rid)
        if folder.is_symlink() or not folder.is_dir():
            problems = [f"{folder} is a {'link' if folder.is_symlink() else 'file'}, not a folder a build made"]
        elif not (episode.exists() or episode.is_symlink()):
            problems = [f"{episode}: missing (a build's route folder appears whole, with it)"]
        elif episode.is_symlink() or not episode.is_file():
            kind = "a link" if episode.is_symlink() else file_kind(episode.stat().st_mode)
            problems = [f"{episode}: is {kind}, not a regular file (a build writes one there)"]
        elif not isinstance(expected, str):
            problems = [f"{episode}: no build recorded its checksum when it finished the route (neither "
                        f"{record_path(root, rid)} nor the manifest's episode_sha256), so it cannot be told from "
                        "a copied or edited one"]
        else:
            by = f"the build's record of the finished route ({record_path(root, rid)})" if own else "dataset.json"
            problems = route_problems(root, rid, expected, worlds, vouched_by=by)[0]
        if problems:
            more = f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else ""
            raise DatasetIntegrityError(
                f"{folder} is not a route this build finished, or was changed since: {problems[0]}{more}. A build "
                f"neither takes it as finished nor overwrites it: delete {folder} to have it built again, move it "
                "away, or build into a new --out")
