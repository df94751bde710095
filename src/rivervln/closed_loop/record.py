"""The episode record, typed: what one closed-loop episode did and what the evaluator knew about it.

:class:`EpisodeRecord` is written by the episode's :class:`~rivervln.closed_loop.probe.EpisodeProbe`
and read by the metrics, the tables, the media and the env. ``to_dict()`` is the JSON that
``eval closed-loop`` writes to ``OUT/episodes/<method>/<id>.json`` (docs/closed_loop.md) and
``from_dict()`` reads it back (strict: a missing or unknown key is a :class:`RecordFormatError`).

Frames and units: poses and paths are world (x m, y m, yaw rad, REP-103); times are episode s;
``trajectory`` is 10 Hz rows of (x, y, yaw, u, v, r, t) in m, rad, m/s, rad/s, s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import Enum

import numpy as np

from rivervln.closed_loop.episodes import EpisodeSpec
from rivervln.closed_loop.record_checks import TRACK_COLUMNS, RecordFormatError, check_record
from rivervln.tasks.plan import PhasePlan
from rivervln.tasks.progress import StageState


class Outcome(str, Enum):
    """How a closed-loop episode ended, the one home of these words (str-valued, as the record stores
    them: ``Outcome.STOPPED == "stopped"``)."""

    STOPPED = "stopped"  # at rest for the rest time
    TIME_LIMIT = "time limit"  # 3x the expert's duration
    COLLISION = "collision"  # the hull touched an obstacle or the bank
    LEFT_WATER = "left the water"
    UNREADABLE = "unreadable instruction"  # the decomposer could not read it: a failure before the start

    __str__ = str.__str__
    __format__ = str.__format__

    @property
    def is_contact(self) -> bool:
        return self in (Outcome.COLLISION, Outcome.LEFT_WATER)


CONTACT = tuple(o.value for o in Outcome if o.is_contact)  # episode outcomes that count as contact


@dataclass
class ObservationEntry:
    """One observation: the evaluator's truth, and what the agent reported after it (None until it
    reports, and for agents without a phase or grounding)."""

    t: float  # s
    pose: list[float]  # world x m, y m, yaw rad
    phase: str | None  # the agent's online phase
    phase_index: int | None
    true_phase: str  # the phase oracle's
    true_phase_index: int
    grounded: int | None  # the true object of the agent's grounded detection (None: none, or a false positive)
    grounded_box: list[float] | None  # normalised x0, y0, x1, y1 of the grounded detection
    grounded_label: str | None  # its detected category
    true_target: int | None  # the oracle's target object of the active stage
    detections: int  # how many detections the agent was shown

    @property
    def grounding_correct(self) -> bool:
        return self.grounded is not None and self.grounded == self.true_target

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: dict) -> ObservationEntry:
        return cls(**_exact(data, cls, "an observation"))


@dataclass
class EpisodeEnd:
    """How the episode ended (the record's ``outcome``): ``reason`` an
    :class:`Outcome` value (None while it runs)."""

    reason: str | None
    terminal_satisfied: bool  # the route's terminal condition holds at the last state
    stages: list[StageState]  # the instruction-critical stages, as the stage tracker judged them
    final_phase: str | None  # the agent's last reported phase
    plan_complete: bool  # that phase is its plan's last

    def to_dict(self) -> dict:
        return {"reason": self.reason, "terminal_satisfied": self.terminal_satisfied,
                "stages": [dataclasses.asdict(st) for st in self.stages], "final_phase": self.final_phase,
                "plan_complete": self.plan_complete}

    @classmethod
    def from_dict(cls, data: dict) -> EpisodeEnd:
        data = _exact(data, cls, "an episode's outcome")
        stages = data["stages"]
        if not isinstance(stages, list):
            raise RecordFormatError("an episode's outcome has 'stages' as a list of stage objects")
        return cls(**data | {"stages": [StageState(**_exact(st, StageState, "a stage")) for st in stages]})


_EXTRAS = ("method", "group", "checkpoint", "plan_source", "metrics", "row")  # added by the evaluator


@dataclass
class EpisodeRecord:
    episode_id: str
    spec: EpisodeSpec
    task: str
    instruction: str
    plan: PhasePlan | None  # the plan the agent followed (None: the instruction was unreadable)
    true_plan: PhasePlan  # the route's plan of this instruction (the oracle's)
    world_seed: int
    family: str
    outcome: EpisodeEnd
    reference_path: np.ndarray  # (N, 2) world m, the expert's path
    reference_length: float  # m
    executed_length: float  # m, of the 20 Hz track
    duration_s: float  # simulated s
    wall_s: float
    trajectory: np.ndarray  # (M, 7) 10 Hz rows of TRACK_COLUMNS
    observations: list[ObservationEntry]
    decisions: list[dict]  # the executor's record of each decision (planning.Executor), with its time "t"
    method: str | None = None
    group: str | None = None
    checkpoint: str | None = None
    plan_source: str | None = None
    metrics: dict | None = None
    row: dict | None = None  # the evaluation's per-episode table row

    @property
    def contact(self) -> bool:
        """The episode ended on contact with a bank or an obstacle."""
        return self.outcome.reason in CONTACT

    def to_dict(self) -> dict:
        out = {"episode_id": self.episode_id, "spec": self.spec.to_dict(), "task": self.task,
               "instruction": self.instruction, "plan": None if self.plan is None else self.plan.to_dict(),
               "true_plan": self.true_plan.to_dict(),
               "world_seed": self.world_seed, "family": self.family, "outcome": self.outcome.to_dict(),
               "reference_path": self.reference_path.tolist(), "reference_length": self.reference_length,
               "executed_length": self.executed_length, "duration_s": self.duration_s, "wall_s": self.wall_s,
               "trajectory": self.trajectory.tolist(), "observations": [o.to_dict() for o in self.observations],
               "decisions": self.decisions}
        return out | {k: getattr(self, k) for k in _EXTRAS if getattr(self, k) is not None}

    @classmethod
    def from_dict(cls, data: dict) -> EpisodeRecord:
        if not isinstance(data, dict):
            raise RecordFormatError(f"an episode record is a JSON object; got {type(data).__name__}")
        names = [f.name for f in dataclasses.fields(cls)]
        missing = [k for k in names if k not in data and k not in _EXTRAS]
        unknown = sorted(set(data) - set(names))
        if missing or unknown:
            raise RecordFormatError(f"the episode record {data.get('episode_id', '?')!r} "
                                    + (f"lacks {missing}" if missing else f"has unknown key(s) {unknown}"))
        check_record(data)
        try:
            return cls(**{k: data[k] for k in names if k in data} | {
                "spec": EpisodeSpec.from_dict(data["spec"]),
                "plan": None if data["plan"] is None else PhasePlan.from_dict(data["plan"]),
                "true_plan": PhasePlan.from_dict(data["true_plan"]), "outcome": EpisodeEnd.from_dict(data["outcome"]),
                "reference_path": np.asarray(data["reference_path"], float).reshape(-1, 2),
                "trajectory": np.asarray(data["trajectory"], float).reshape(-1, len(TRACK_COLUMNS)),
                "observations": [ObservationEntry.from_dict(o) for o in data["observations"]]})
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, RecordFormatError):
                raise
            raise RecordFormatError(f"the episode record {data.get('episode_id', '?')!r} is malformed ({exc})") from exc


def _exact(data, cls, what: str) -> dict:
    """``data`` as the keyword arguments of dataclass ``cls``: every field, nothing else."""
    if not isinstance(data, dict):
        raise RecordFormatError(f"{what} is a JSON object; got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    if set(data) != names:
        raise RecordFormatError(f"{what} has keys {sorted(data)}; expected {sorted(names)}")
    return data
