"""What an episode record's JSON must hold before anything reads it (the metrics, the media, the bags of
``export-mcap``, a resumed evaluation): every number finite, every array of its shape, every time from
0 on and never going back, every phase index one of its plan's. :func:`check_record` raises
:class:`RecordFormatError` naming the field (``observations[3].pose``)."""

from __future__ import annotations

import numpy as np

from rivervln.data.format import MAX_TIME
from rivervln.errors import RiverVLNError
from rivervln.tasks.plan import PHASES


class RecordFormatError(RiverVLNError, ValueError):
    """An episode record's JSON lacks a key, has an unknown one, or a value of the wrong shape."""


DECISION_NUMBERS = ("t", "anchor", "waypoints", "path")  # what the metrics, the bags and the media read of a decision
TRACK_COLUMNS = ("x", "y", "yaw", "u", "v", "r", "t")  # a trajectory row: m, m, rad, m/s, m/s, rad/s, s
# field -> (shape: None a number, (n,) n numbers, (rows at least, width or widths) a table), lowest, highest
SHAPES = {
    "trajectory": ((1, (len(TRACK_COLUMNS),)), None, None), "reference_path": ((2, (2,)), None, None),
    "reference_length": (None, 0.0, None), "executed_length": (None, 0.0, None),
    "duration_s": (None, 0.0, MAX_TIME), "wall_s": (None, 0.0, None),
    "t": (None, 0.0, MAX_TIME), "pose": ((3,), None, None), "grounded_box": ((4,), None, None),
    "anchor": ((3,), None, None), "waypoints": ((3, (2, 3)), None, None), "path": ((1, (2,)), None, None),
}
OBSERVATION_KINDS = {"phase": (str, type(None)), "phase_index": (int, type(None)), "true_phase": str,
                     "true_phase_index": int, "grounded": (int, type(None)), "grounded_label": (str, type(None)),
                     "true_target": (int, type(None)), "detections": int}
TEXT = ("episode_id", "task", "instruction", "family")


def check_record(data: dict) -> None:
    """Refuse a record no episode wrote: NaN or infinities, arrays of another shape, negative or
    backward times, an observation's phase index outside its plan (see the module's docstring)."""
    rid = data.get("episode_id", "?")

    def fail(message: str):
        raise RecordFormatError(f"the episode record {rid!r:.80}: {message}")

    for key in TEXT:
        if not isinstance(data[key], str):
            fail(f"{key} must be text; got {data[key]!r:.40}")
    if isinstance(data["world_seed"], bool) or not isinstance(data["world_seed"], int):
        fail(f"world_seed must be a whole number; got {data['world_seed']!r:.40}")
    observations, decisions = data["observations"], data["decisions"]
    if not isinstance(observations, list) or not observations or not all(isinstance(o, dict) for o in observations):
        fail("'observations' must be a non-empty list of objects (an episode observes at its start)")
    if not isinstance(decisions, list) or not all(isinstance(d, dict) for d in decisions):
        fail("'decisions' must be a list of objects")
    fields = [(k, k, data[k]) for k in ("trajectory", "reference_path", "reference_length", "executed_length",
                                        "duration_s", "wall_s")]
    for i, o in enumerate(observations):
        fields += [(f"observations[{i}].{k}", k, o.get(k)) for k in ("t", "pose", "grounded_box")
                   if k != "grounded_box" or o.get(k) is not None]
    for i, d in enumerate(decisions):
        fields += [(f"decisions[{i}].{k}", k, d.get(k)) for k in DECISION_NUMBERS if k in d or k == "t"]
    for where, key, value in fields:
        _check_numbers(where, value, *SHAPES[key], fail)
    times = np.asarray(data["trajectory"], float)[:, -1]
    _never_back("trajectory's t", times, fail)
    if times[0] < 0 or times[-1] > MAX_TIME:
        fail(f"the trajectory's times must lie in [0, {MAX_TIME:g}] s")
    _never_back("observations' t", np.array([o["t"] for o in observations], float), fail)
    _never_back("decisions' t", np.array([d["t"] for d in decisions], float), fail)
    _check_phases(data, observations, fail)


def _check_numbers(where: str, value, shape, low, high, fail) -> None:
    try:
        numbers = np.asarray(value, float) if value is not None and not isinstance(value, (str, bool)) else None
    except (TypeError, ValueError):
        numbers = None
    if numbers is None:
        fail(f"{where} must be a number or a list of numbers; got {value!r:.60}")
    bad = ~np.isfinite(numbers)
    if bad.any():
        at = f" (first at row {int(np.argwhere(bad)[0][0])})" if numbers.ndim else ""
        fail(f"{where} holds NaN or infinite values{at}; a record rivervln wrote never does. Run the episode again")
    if shape is None:
        if numbers.ndim:
            fail(f"{where} is malformed: one number, not {value!r:.60}")
        if (low is not None and numbers < low) or (high is not None and numbers > high):
            fail(f"{where} must lie in [{low:g}, {high if high is not None else float('inf'):g}]; got {value!r:.40}")
    elif len(shape) == 1 and numbers.shape != shape:
        fail(f"{where} is malformed: a list of {shape[0]} numbers, not of shape {numbers.shape}")
    elif len(shape) == 2 and (numbers.ndim != 2 or len(numbers) < shape[0] or numbers.shape[1] not in shape[1]):
        width = " or ".join(map(str, shape[1]))
        fail(f"{where} is malformed: at least {shape[0]} row(s) of {width} numbers, not of shape {numbers.shape}")


def _never_back(what: str, times: np.ndarray, fail) -> None:
    if len(times) > 1 and (np.diff(times) < 0).any():
        fail(f"the {what} goes back in time at entry {int(np.flatnonzero(np.diff(times) < 0)[0]) + 1}")


def _check_phases(data: dict, observations: list[dict], fail) -> None:
    """Each observation's fields of their kinds, its phases known and its indices within the plans."""
    plan, true_plan = data["plan"], data["true_plan"]
    sizes = {"true_phase_index": _phase_count(true_plan), "phase_index": _phase_count(plan)}
    for i, o in enumerate(observations):
        for key, kinds in OBSERVATION_KINDS.items():
            if key not in o:  # a missing key is named with the others (record._exact)
                continue
            value = o[key]
            if isinstance(value, bool) or not isinstance(value, kinds):  # no field of an observation is a flag
                names = " or ".join(k.__name__ for k in np.atleast_1d(kinds)).replace("NoneType", "null")
                fail(f"observations[{i}].{key} must be of type {names}; got {value!r:.40}")
        for key in ("phase", "true_phase"):
            if o.get(key) is not None and o[key] not in PHASES:
                fail(f"observations[{i}].{key} {o[key]!r:.40} is not one of {list(PHASES)}")
        for key, n in sizes.items():
            if o.get(key) is not None and n is not None and not 0 <= o[key] < n:
                fail(f"observations[{i}].{key} {o[key]} is not a phase of its plan (0 to {n - 1})")
        if o.get("detections", 0) < 0:
            fail(f"observations[{i}].detections must not be negative")


def _phase_count(plan) -> int | None:
    phases = plan.get("phases") if isinstance(plan, dict) else None
    return len(phases) if isinstance(phases, list) else None
