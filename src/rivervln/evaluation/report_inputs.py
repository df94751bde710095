"""What ``rivervln report`` reads from an ``eval closed-loop`` folder, each file checked before it is used.

    RUN/eval_info.json                      its ``per_episode`` rows (method, group, episode id, success)
    RUN/episodes/<method>/<episode_id>.json the record of each row (:class:`EpisodeRecord`), which must be
                                            that row's episode, of that method, with the row's success
    RUN/media/<method>/<episode_id>.png     the episode's map, where the evaluation drew one (``--videos``)

Every file is read bounded (:mod:`rivervln.utils.bounded_read`); a missing, garbled or inconsistent one is a
:class:`ReportError` naming it and saying what to do, before anything is written.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from rivervln.closed_loop.record import EpisodeRecord, RecordFormatError
from rivervln.errors import RiverVLNError
from rivervln.evaluation.closed_loop_outputs import INFO_FILE
from rivervln.utils.bounded_read import MiB, read_bounded, read_text_bounded

MAX_MAP_BYTES = 32 * MiB  # a map the evaluation draws is ~120 kB
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,199}")  # a method's or an episode's name: one path part
ROW_FIELDS = {"episode_id": str, "method": str, "group": str, "success": bool}  # what the report reads of a row


class ReportError(RiverVLNError, ValueError):
    """An evaluation folder the report cannot read: no or a garbled ``eval_info.json``, or an episode record
    that is missing, garbled or not the one its row names."""


def _rerun(run: Path) -> str:
    return f"run `rivervln eval closed-loop ... --out {run}` again to rewrite it (its episode records are reused)"


def read_rows(run: Path) -> list[dict]:
    """``RUN/eval_info.json``'s ``per_episode`` rows, each with the fields the report reads, of their types."""
    path = Path(run) / INFO_FILE
    if not path.exists():
        raise ReportError(f"{run} has no {INFO_FILE}: give the folder an `eval closed-loop` run wrote (its --out)")
    info = _json(path, "evaluation info", _rerun(run))
    rows = info.get("per_episode") if isinstance(info, dict) else None
    if not isinstance(rows, list):
        raise ReportError(f"{path} has no 'per_episode' list: it is no {INFO_FILE} of `eval closed-loop`; "
                          f"{_rerun(run)}")
    if not rows:
        raise ReportError(f"{path} lists no episode; evaluate at least one (--trials 1)")
    seen = set()
    for i, row in enumerate(rows):
        where = f"{path}: per_episode[{i}]"
        if not isinstance(row, dict):
            raise ReportError(f"{where} is not an object; {_rerun(run)}")
        for key, kind in ROW_FIELDS.items():
            if not isinstance(row.get(key), kind):
                raise ReportError(f"{where} has no {key} of type {kind.__name__} (got {row.get(key)!r:.40}); "
                                  f"{_rerun(run)}")
        for key in ("episode_id", "method"):
            if not NAME.fullmatch(row[key]) or ".." in row[key]:
                raise ReportError(f"{where}.{key} {row[key]!r:.60} is not a file name an evaluation writes; "
                                  f"{_rerun(run)}")
        if (row["method"], row["episode_id"]) in seen:
            raise ReportError(f"{where} repeats episode {row['episode_id']} of {row['method']}; {_rerun(run)}")
        seen.add((row["method"], row["episode_id"]))
    return rows


def _json(path: Path, what: str, fix: str):
    """The JSON value of the file ``path`` (the ``what``), read bounded; a :class:`ReportError` saying ``fix``."""
    try:
        return json.loads(read_text_bounded(path, ReportError, what))
    except ReportError:
        raise
    except RecursionError:
        raise ReportError(f"{path} is nested too deeply to read: it is no {what} rivervln wrote; {fix}") from None
    except (OSError, ValueError) as exc:  # a folder, no permission, not UTF-8, not JSON
        raise ReportError(f"{path} cannot be read as JSON ({exc}); {fix}") from None


def record_path(run: Path, method: str, episode_id: str) -> Path:
    return Path(run) / "episodes" / method / f"{episode_id}.json"


def map_path(run: Path, method: str, episode_id: str) -> Path:
    return Path(run) / "media" / method / f"{episode_id}.png"


def read_record(run: Path, row: dict) -> EpisodeRecord:
    """The episode record of an ``eval_info.json`` row, shown to be that row's: its episode id, its method and
    its own row's success."""
    path = record_path(run, row["method"], row["episode_id"])
    if not path.exists():
        raise ReportError(f"{path} is missing, though {INFO_FILE} lists the episode; {_rerun(run)}")
    data = _json(path, "episode record", f"delete it and {_rerun(run)}")
    try:
        record = EpisodeRecord.from_dict(data)
    except RecordFormatError as exc:
        raise ReportError(f"{path}: {exc}; delete it and {_rerun(run)}") from None
    except (KeyError, TypeError, ValueError) as exc:  # a spec or a plan of another shape
        raise ReportError(f"{path} is no episode record ({type(exc).__name__}: {exc}); delete it and "
                          f"{_rerun(run)}") from None
    own = record.row if isinstance(record.row, dict) else {}
    wrong = [f"{what} {got!r:.40}, not {want!r:.40}" for what, got, want in (
        ("its episode_id is", record.episode_id, row["episode_id"]), ("its method is", record.method, row["method"]),
        ("its row's success is", own.get("success"), row["success"])) if got != want]
    if wrong:
        raise ReportError(f"{path} is not the episode {INFO_FILE} lists ({'; '.join(wrong)}); {_rerun(run)}")
    return record


def read_map(run: Path, method: str, episode_id: str) -> bytes | None:
    """The PNG bytes of an episode's map, None where the evaluation drew none; a file there that is no PNG
    is a :class:`ReportError`."""
    path = map_path(run, method, episode_id)
    if not path.exists():
        return None
    try:
        data = read_bounded(path, ReportError, "episode map", limit=MAX_MAP_BYTES)
    except OSError as exc:
        raise ReportError(f"{path} cannot be read ({exc}); delete it or {_rerun(run)}") from None
    if not data.startswith(PNG_SIGNATURE):
        raise ReportError(f"{path} is not a PNG image; delete it or {_rerun(run)}")
    return data
