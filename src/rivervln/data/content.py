"""What the loader checks of a route's content before anything reads it: the episode file's parts (its
summary's numbers and the route among them), the frame table's columns, a frame's grounding boxes and
the expert's paths. Each check raises :class:`DatasetFormatError` naming the file, the frame and the
field, so a damaged route is refused where it is read, never shown, exported or trained on."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa

from rivervln.data.format import MAX_TIME, SPLITS, DatasetFormatError
from rivervln.tasks.plan import PHASES, PhasePlan
from rivervln.tasks.route import Route, RouteFormatError
from rivervln.world.validation import COORD_LIMIT

EPISODE_KEYS = {"spec": dict, "instructions": list, "expert": dict, "summary": dict, "files": dict}  # and their types
NUMERIC_COLUMNS = ("t", "travel", "x", "y", "yaw", "u", "v", "r", "dx", "dy", "dyaw")
INTEGER_COLUMNS = ("frame", "phase_index", "target_id")
STRING_COLUMNS = ("phase", "boxes", "image")
REBUILD = "rebuild the route with `rivervln dataset build`"
YAW_LIMIT = 4 * math.pi  # rad: a build writes headings wrapped to [-pi, pi], an import its odometry's

# summary key -> (kinds, lowest value): what `dataset stats` adds up; every number finite
SUMMARY_NUMBERS = {"frames": (int, 1), "instructions": (int, 1), "phases": (int, 1), "boxes": (int, 0),
                   "length_m": ((int, float), 0.0), "duration_s": ((int, float), 0.0)}


def check_episode(path: Path, data: dict) -> None:
    """The parts of an episode file every reader relies on: the summary (:func:`check_summary`), the
    spec's task and split, the source, the route (``Route.from_dict``; an imported run has none)."""
    check_summary(path, data["summary"], len(data["instructions"]))
    for i, item in enumerate(data["instructions"]):  # an empty instruction is no instruction
        text = item.get("instruction") if isinstance(item, dict) else None
        if not isinstance(text, str) or not text.strip():
            raise DatasetFormatError(f"{path}: instructions[{i}].instruction must be a non-empty text; got "
                                     f"{text!r:.40}; {REBUILD}")
    spec = data["spec"]
    if not isinstance(spec.get("task"), str) or spec.get("split") not in SPLITS:
        raise DatasetFormatError(f"{path}: spec must name its 'task' and its 'split' (one of {list(SPLITS)}); "
                                 f"{REBUILD}")
    if not isinstance(data.get("source", {}), dict):
        raise DatasetFormatError(f"{path}: 'source' must be an object; {REBUILD}")
    if data.get("route") is None and data.get("world") is not None:  # only an imported run has neither
        raise DatasetFormatError(f"{path}: lacks its 'route'; {REBUILD}")
    if data.get("route") is not None:
        try:
            Route.from_dict(data["route"])
        except RouteFormatError as exc:
            raise DatasetFormatError(f"{path}: {exc}; {REBUILD}") from None


def check_summary(path: Path, summary: dict, instructions: int) -> None:
    """The summary's counts whole numbers (frames, instructions, phases at least 1), its length and
    duration finite and not negative, its phase names the phases' (as many as it counts), its
    instruction count the file's."""
    for key, (kinds, low) in SUMMARY_NUMBERS.items():
        value = summary.get(key)
        if isinstance(value, bool) or not isinstance(value, kinds) or not low <= value < math.inf:
            kind = "a whole number" if kinds is int else "a finite number"
            raise DatasetFormatError(f"{path}: summary.{key} must be {kind} of at least {low}; got {value!r:.40}; "
                                     f"{REBUILD}")
    names = summary.get("phase_names")
    if not isinstance(names, list) or len(names) != summary["phases"] or not all(n in PHASES for n in names):
        raise DatasetFormatError(f"{path}: summary.phase_names must list its {summary['phases']} phases, each one of "
                                 f"{list(PHASES)}; got {names!r:.80}; {REBUILD}")
    if summary["instructions"] != instructions:
        raise DatasetFormatError(f"{path}: summary.instructions is {summary['instructions']} but the file holds "
                                 f"{instructions}; {REBUILD}")


def check_schema(path: Path, schema: pa.Schema) -> None:
    """Each column of the frame table of its kind: numbers, whole numbers, text."""
    for names, test, kind in ((NUMERIC_COLUMNS, _is_number, "numbers"), (INTEGER_COLUMNS, pa.types.is_integer,
                              "whole numbers"), (STRING_COLUMNS, _is_text, "text")):
        for name in names:
            if not test(schema.field(name).type):
                raise DatasetFormatError(f"{path}: column {name!r} must hold {kind}; it holds "
                                         f"{schema.field(name).type}; {REBUILD}")


def _is_number(kind) -> bool:
    return pa.types.is_floating(kind) or pa.types.is_integer(kind)


def _is_text(kind) -> bool:
    return pa.types.is_string(kind) or pa.types.is_large_string(kind)


def check_frames(path: Path, cols: dict[str, np.ndarray], plans: list[PhasePlan],
                 object_ids: set[int] | None = None) -> None:
    """A frame table the loader can use: rows; finite numbers; whole numbers without gaps (nulls);
    frames numbered 0 to n-1 in order; times from 0 on, never back; travel from 0 on, never back;
    positions within ``COORD_LIMIT`` of the world origin, headings within ``YAW_LIMIT``; known
    phases, each frame's ``phase_index`` a phase of every plan of the route (the training samples
    index each) and its ``phase`` that of the first (the oracle's); each ``target_id`` -1 (none) or,
    given the world's ``object_ids``, one of them; image names of text without NUL."""
    if not len(cols["frame"]):
        raise DatasetFormatError(f"{path}: the frame table has no rows; rebuild the route")
    for name in NUMERIC_COLUMNS:
        _first_bad(path, name, ~np.isfinite(np.asarray(cols[name], float)), "is not finite (NaN or inf)")
    for name in INTEGER_COLUMNS:
        if not np.issubdtype(np.asarray(cols[name]).dtype, np.integer):
            raise DatasetFormatError(f"{path}: column {name!r} has empty (null) values; {REBUILD}")
    frame = np.asarray(cols["frame"])
    _first_bad(path, "frame", frame != np.arange(len(frame)), "is not the frame's number (0 to n-1 in order)")
    travel = np.asarray(cols["travel"], float)
    _first_bad(path, "travel", travel < 0, "is negative")
    _first_bad(path, "travel", np.r_[False, np.diff(travel) < 0], "goes back (travel never decreases)")
    for name in ("x", "y"):
        _first_bad(path, name, np.abs(np.asarray(cols[name], float)) > COORD_LIMIT,
                   f"is not a position within {COORD_LIMIT:g} m of the world origin")
    _first_bad(path, "yaw", np.abs(np.asarray(cols["yaw"], float)) > YAW_LIMIT,
               f"is not a heading within +-{YAW_LIMIT:.4g} rad (4 pi)")
    target = np.asarray(cols["target_id"])
    _first_bad(path, "target_id", target < -1, "is not an object id (or -1 for none)")
    if object_ids is not None:
        known = np.array(sorted(object_ids | {-1}))
        _first_bad(path, "target_id", ~np.isin(target, known), "names no object of the route's world")
    t = np.asarray(cols["t"], float)
    _first_bad(path, "t", (t < 0) | (t > MAX_TIME), f"is not a time in [0, {MAX_TIME:g}] s")
    _first_bad(path, "t", np.r_[False, np.diff(t) < 0], "goes back in time")
    unknown = sorted(set(map(str, cols["phase"])) - set(PHASES))
    if unknown:
        raise DatasetFormatError(f"{path}: unknown phase name(s) {unknown[:5]}; the phases are {list(PHASES)}")
    index = np.asarray(cols["phase_index"])
    n = min(len(p.phases) for p in plans)
    _first_bad(path, "phase_index", (index < 0) | (index >= n), f"is not a phase of the route's plans (0 to {n - 1})")
    names = np.array(plans[0].names, dtype=object)[index]
    _first_bad(path, "phase", names != np.asarray(cols["phase"], dtype=object),
               "is not the phase its phase_index names in the route's first plan")
    images = cols["image"]
    _first_bad(path, "image", np.array([not isinstance(v, str) or not v or "\x00" in v for v in images], bool),
               "is not a file name (empty, null or holding NUL)")


def _first_bad(path: Path, name: str, bad: np.ndarray, what: str) -> None:
    if bad.any():
        raise DatasetFormatError(f"{path}: column {name!r} {what} at frame {int(np.flatnonzero(bad)[0])}; "
                                 "rebuild the route")


BOX_NUMBERS = {"box": 4, "box_norm": 4, "pixels": 0, "range_m": 0, "bearing": 0}  # numeric box fields, their lengths
BOX_KEYS = {"object_id": int, "category": str, "attributes": dict, "truncated": bool}


def check_box(box: dict, where: str) -> None:
    """A grounding box of the frame table: every key of ``GroundingBox.to_dict()``, its numbers finite
    (NaN in a bearing or a box would flow into the features, the exports and the bags)."""
    missing = sorted((set(BOX_NUMBERS) | set(BOX_KEYS)) - set(box))
    if missing:
        raise DatasetFormatError(f"{where} lacks {missing}; rebuild the route")
    for key, kind in BOX_KEYS.items():
        if not isinstance(box[key], kind) or (kind is int and isinstance(box[key], bool)):
            raise DatasetFormatError(f"{where}: {key!r} must be of type {kind.__name__}; got {box[key]!r:.40}")
    for key, n in BOX_NUMBERS.items():
        value = box[key]
        values = value if n and isinstance(value, list) and len(value) == n else [value] if not n else None
        if values is None or not all(finite_number(v) for v in values):
            shape = f"a list of {n} finite numbers" if n else "a finite number"
            raise DatasetFormatError(f"{where}: {key!r} must be {shape}; got {value!r:.60}")


def finite_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def finite_rows(value, width: int, where: str) -> np.ndarray:
    """``value`` as a (N >= 1, width) float array of finite numbers; :class:`DatasetFormatError` naming
    ``where`` and the first bad row otherwise."""
    try:
        rows = np.asarray(value, float)
    except (TypeError, ValueError):
        rows = None
    if rows is None or rows.ndim != 2 or rows.shape[1] != width or not len(rows):
        raise DatasetFormatError(f"{where} must be a list of rows of {width} numbers; rebuild the route")
    bad = ~np.isfinite(rows).all(axis=1)
    if bad.any():
        raise DatasetFormatError(f"{where} is not finite (NaN or inf) at row {int(np.flatnonzero(bad)[0])}; "
                                 "rebuild the route")
    return rows
