"""What ``rivervln report`` reads from an ``eval closed-loop`` folder, each file checked before it is used.

    RUN/eval_info.json                      its ``per_episode`` rows (method, group, episode id, success)
    RUN/episodes/<method>/<episode_id>.json the record of each row (:class:`EpisodeRecord`), and no other
    RUN/episodes/<method>.inputs.json       what the method's records were computed from (as ``eval
                                            closed-loop`` demands of records it reuses; :func:`check_inputs_records`)
    RUN/media/<method>/<episode_id>.png     the episode's map, where the evaluation drew one (``--videos``)

Nothing the page shows is taken on trust from a file that can be edited by hand. Each record must be its
row's episode, of its method and group, and hold what ``eval closed-loop`` demands of a record it reuses:
its stored metrics and row those recomputed from it (:func:`own_run_differences`: the metrics of its
trajectory, observations and outcome, :func:`episode_metrics`) and its inputs what its spec makes (the
instruction, world seed, plans, reference path and start: :func:`input_differences`); its row in
``eval_info.json`` must be that recomputed row, and ``eval_info.json``'s ``aggregated`` and
``pc_success`` what the recomputed rows add up to (:func:`run_aggregates`). The folder's records must be
the rows' (a failed episode's row dropped, its record left, would raise the SR). The page is then made
from the recomputed rows.

Every file is read bounded (:mod:`rivervln.utils.bounded_read`); a missing, garbled or inconsistent one is a
:class:`ReportError` naming it and saying what to do, before anything is written.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from rivervln.closed_loop.record import EpisodeRecord, RecordFormatError
from rivervln.errors import RiverVLNError
from rivervln.evaluation.closed_loop_metrics import run_aggregates
from rivervln.evaluation.closed_loop_outputs import INFO_FILE, differences, own_run_differences
from rivervln.evaluation.episode_inputs import inputs_name, is_inputs_record
from rivervln.evaluation.record_inputs import input_differences, spec_inputs
from rivervln.tasks.splits import TEST_UNSEEN
from rivervln.utils.bounded_read import MiB, read_bounded, read_text_bounded

MAX_MAP_BYTES = 32 * MiB  # a map the evaluation draws is ~120 kB
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,199}")  # a method's or an episode's name: one path part
ROW_FIELDS = {"episode_id": str, "method": str, "group": str, "success": bool}  # what the report reads of a row


class ReportError(RiverVLNError, ValueError):
    """An evaluation folder the report cannot read: no or a garbled ``eval_info.json``, an episode record
    that is missing, garbled or not the one its row names, a record or an aggregate that is not what its
    episode's run makes (edited by hand), or a record no row lists."""


def _rerun(run: Path) -> str:
    return f"run `rivervln eval closed-loop ... --out {run}` again to rewrite it (its episode records are reused)"


def read_rows(run: Path) -> list[dict]:
    """``RUN/eval_info.json``'s ``per_episode`` rows, each with the fields the report reads, of their types."""
    return read_info(run)["per_episode"]


def read_info(run: Path) -> dict:
    """``RUN/eval_info.json``, its ``per_episode`` rows each with the fields the report reads, of their types."""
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
    return info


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


def read_record(run: Path, row: dict, made: dict | None = None) -> tuple[EpisodeRecord, dict]:
    """The episode record of an ``eval_info.json`` row, and its row as its run makes it, once it is shown to
    be that row's (its episode id, method and group), to hold the metrics and row of its own run, to be
    of its spec's inputs and to have the row ``eval_info.json`` gives it. ``made``: spec -> its
    :func:`spec_inputs`, shared between calls (every method's record of an episode has one spec)."""
    path = record_path(run, row["method"], row["episode_id"])
    if not path.exists():
        raise ReportError(f"{path} is missing, though {INFO_FILE} lists the episode; {_rerun(run)}")
    redo = f"delete it and {_rerun(run)}"
    data = _json(path, "episode record", redo)
    try:
        record = EpisodeRecord.from_dict(data)
    except RecordFormatError as exc:
        raise ReportError(f"{path}: {exc}; {redo}") from None
    except (KeyError, TypeError, ValueError) as exc:  # a spec or a plan of another shape
        raise ReportError(f"{path} is no episode record ({type(exc).__name__}: {exc}); {redo}") from None
    wrong = [f"{what} {got!r:.40}, not {want!r:.40}" for what, got, want in (
        ("its episode_id is", record.episode_id, row["episode_id"]), ("its method is", record.method, row["method"]),
        ("its group is", record.group, row["group"])) if got != want]
    if wrong:
        raise ReportError(f"{path} is not the episode {INFO_FILE} lists ({'; '.join(wrong)}); {_rerun(run)}")
    truth, wrong = own_run_differences(record, data, row["episode_id"], row["method"], row["group"])
    route = record.spec.route  # a task's group holds its episodes, Test-Unseen's that split's
    if row["group"] not in {route.task} | ({TEST_UNSEEN} if route.split == TEST_UNSEEN else set()):
        wrong.append(f"its group {row['group']!r:.40} is neither its task {route.task!r} nor its split")
    if wrong:
        raise ReportError(f"{path} disagrees with its own run ({'; '.join(wrong[:3])}): its results are not "
                          f"those of its trajectory and outcome (edited by hand?); {redo}")
    key = json.dumps(record.spec.to_dict(), sort_keys=True)
    made = {} if made is None else made
    try:
        if key not in made:
            made[key] = spec_inputs(record.spec)
    except RiverVLNError as exc:  # a spec no route is found for
        raise ReportError(f"{path}: its spec makes no episode ({type(exc).__name__}: {exc}); {redo}") from None
    foreign = input_differences(record, record.spec, made[key])
    if foreign:
        raise ReportError(f"{path} is no episode of its own spec ({'; '.join(foreign[:3])}): its results are not "
                          f"its episode's; {redo}")
    listed = differences("row", row, truth, "its record's")
    if listed:
        raise ReportError(f"{Path(run) / INFO_FILE}'s row of {row['method']}'s {row['episode_id']} disagrees with "
                          f"the episode's record {path} ({'; '.join(listed[:3])}): it was edited by hand; "
                          f"{_rerun(run)}")
    return record, truth


def check_aggregates(run: Path, info: dict, rows: list[dict]) -> None:
    """``eval_info.json``'s ``aggregated`` and ``pc_success`` must be what ``rows`` (the records' own rows)
    add up to, for every method and group it or the rows name."""
    aggregated = _keyed(info.get("aggregated"))
    methods = list(dict.fromkeys([*(r["method"] for r in rows), *aggregated]))
    groups = list(dict.fromkeys([*(r["group"] for r in rows),
                                 *(g for m in methods for g in _keyed(aggregated.get(m)) if g != "average")]))
    want = run_aggregates(rows, methods, groups)
    wrong = [d for k in ("aggregated", "pc_success") for d in differences(k, info.get(k), want[k], "its records'")]
    if wrong:
        raise ReportError(f"{Path(run) / INFO_FILE} does not add up its episode records ({'; '.join(wrong[:3])}): "
                          f"it was edited by hand; {_rerun(run)}")


def _keyed(value) -> dict:
    return value if isinstance(value, dict) else {}


def check_no_other_records(run: Path, rows: list[dict]) -> None:
    """Every episode record under ``RUN/episodes`` is one ``eval_info.json`` lists (a failed episode's row
    dropped, its record left there, would otherwise raise its method's SR unseen)."""
    listed = {record_path(run, r["method"], r["episode_id"]) for r in rows}
    folder = Path(run) / "episodes"
    others = sorted(p for m in (sorted(folder.iterdir()) if folder.is_dir() else []) if m.is_dir()
                    for p in m.glob("*.json") if p not in listed)
    if others:
        raise ReportError(f"{others[0]} is an episode record {INFO_FILE} does not list"
                          f"{f' (and {len(others) - 1} more)' if len(others) > 1 else ''}: its row was dropped, "
                          f"or it is of another evaluation into this folder; {_rerun(run)} with its episodes, or "
                          f"move it out of the folder")


def check_inputs_records(run: Path, rows: list[dict]) -> None:
    """Every method the rows name has its ``RUN/episodes/<method>.inputs.json``, a record of its inputs as
    ``eval closed-loop`` writes it: that run refuses records without one (they may be of another
    checkpoint or configuration), so the report does too."""
    for method in dict.fromkeys(r["method"] for r in rows):
        path = Path(run) / inputs_name(method)
        if not path.is_file():
            raise ReportError(f"{path} is missing: the episode records of {method} cannot be told to be of one "
                              f"checkpoint and configuration (`eval closed-loop` refuses them too); {_rerun(run)}")
        if not is_inputs_record(path, method):
            raise ReportError(f"{path} is no record of {method}'s inputs as `eval closed-loop` writes it; "
                              f"delete it and {_rerun(run)}")


def missing_maps(rows: list[dict], drawn: set[tuple[str, str]]) -> list[tuple[str, str]]:
    """(method, episode id) of the rows whose map is not in ``drawn`` (those read): the page names them
    (an evaluation draws the first ``--videos`` episodes' of each task; one it drew may be deleted since)."""
    return [(r["method"], r["episode_id"]) for r in rows if (r["method"], r["episode_id"]) not in drawn]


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
