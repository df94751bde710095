"""A reused episode record's own inputs: the fields of a record that its episode was run from, not what it did.

An episode is a pure function of its spec (route, instruction index, trial) and the method's inputs
(:mod:`rivervln.evaluation.episode_inputs`). Its record also keeps what the spec made: the episode's
id, its task, the instruction's text, the plan the agent followed (the rule decomposer's reading) and
where it came from, the route's true plan, the world's seed and family, the expert's reference path
and length, and the trial's start (the first observation, at the seeded heading offset). The metrics
read several of them (SPL the reference length, nDTW the path, P-Acc the plans), so a record whose
instruction or world seed was edited by hand, with its metrics made to match, would be reported as
this run's result. Before a record is reused, :func:`input_differences` makes those fields again
from the spec this run would run and names each one that differs (``rivervln report`` checks its
records the same way).
"""

from __future__ import annotations

import json

import numpy as np

from rivervln.closed_loop import EpisodeSpec, Scenario
from rivervln.closed_loop.record import EpisodeRecord
from rivervln.vessel import VesselState

SHOWN = 60  # characters of a value a difference quotes


def spec_inputs(spec: EpisodeSpec) -> dict:
    """What ``spec`` makes of a record's input fields (its scenario built once: about 0.15 s; every method's
    record of one episode is checked against the same)."""
    sc = Scenario(spec)
    plan, source = sc.decomposed_plan()
    s0 = sc.start_state
    return {"fields": {"episode_id": spec.episode_id, "spec": _json(spec.to_dict()), "task": sc.route.task,
                       "instruction": sc.instruction, "world_seed": sc.world.seed, "family": sc.world.family,
                       "reference_length": sc.reference_length, "plan_source": source},
            "plans": {"plan": plan, "true_plan": sc.plan},
            "reference_path": np.round(sc.reference_path, 3),  # as the record keeps it
            "start": np.round(VesselState.from_pose(s0[:3], u=float(s0[3])).pose, 4).tolist()}


def input_differences(record: EpisodeRecord, spec: EpisodeSpec, made: dict | None = None) -> list[str]:
    """Each input field of ``record`` that is not what ``spec`` makes ("its instruction is '...', its spec's
    '...'"); empty where the record is an episode of ``spec``. ``made``: :func:`spec_inputs` of ``spec``,
    where the caller has it already."""
    made = spec_inputs(spec) if made is None else made
    want = made["fields"]
    got = {k: _json(record.spec.to_dict()) if k == "spec" else getattr(record, k) for k in want}
    wrong = [f"its {k} is {_shown(got[k])}, its spec's {_shown(v)}" for k, v in want.items()
             if not _equal(got[k], v)]
    for name, theirs in made["plans"].items():
        mine = getattr(record, name)
        if (None if mine is None else mine.to_dict()) != (None if theirs is None else theirs.to_dict()):
            wrong.append(f"its {name} is not the one its spec's instruction makes")
    path = made["reference_path"]
    if record.reference_path.shape != path.shape or not np.array_equal(record.reference_path, path):
        wrong.append("its reference_path is not its route's expert path")
    start, first = made["start"], record.observations[0] if record.observations else None
    if first is None or first.t != 0.0 or list(first.pose) != start:
        wrong.append(f"its first observation is {_shown(None if first is None else [first.t, *first.pose])}, not "
                     f"at the trial's start {_shown([0.0, *start])}")
    return wrong


def _equal(a, b) -> bool:
    """Equal, and of one kind: numbers (an int, a float, numpy's) by value, anything else by type and value."""
    numbers = all(isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool) for x in (a, b))
    return a == b if numbers else type(a) is type(b) and a == b


def _json(value):
    return json.loads(json.dumps(value))  # as a record keeps it (tuples are lists)


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= SHOWN else text[:SHOWN] + "..."
