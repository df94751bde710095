"""Sample a route of one of the six task families on a world (seeded; None if the world has no fit)."""

from __future__ import annotations

import numpy as np

from rivervln.tasks.features import Feature, features_on, fork_on, landmarks_on, neutral_opening, openings_of
from rivervln.tasks.plan import Phase
from rivervln.tasks.route import TASK_FAMILIES, Route, SubGoal, Terminal, route_path
from rivervln.world import World

LEAD_IN = (40.0, 60.0)  # m of river before the first sub-goal, for search and approach
AFTER_GOAL = 12.0  # m past a pass plane (or past a fork's bend) before the next stage may start
TERMINAL_REACH = 35.0  # m past the last stage within which the terminal stage lies (plus room to sidle)


TURN_SIDES = {"l-turn": "left", "r-turn": "right"}


def sample_route(world: World, task: str, rng: np.random.Generator, turn_side: str | None = None) -> Route | None:
    """``turn_side`` ("left"/"right") makes a Long route turn that way at its fork (the dataset balances
    the instructed side within each split); the turn tasks' side is their own."""
    if task not in TASK_FAMILIES:
        raise ValueError(f"unknown task family {task!r}; choose one of {TASK_FAMILIES}")
    if turn_side not in (None, "left", "right"):
        raise ValueError(f"turn_side must be None, 'left' or 'right'; got {turn_side!r}")
    leaves = world.leaves()
    side = TURN_SIDES.get(task, turn_side if task == "long" else None)
    if side is not None:
        leaves = [leaf for leaf in leaves if (f := fork_on(world, leaf)) is not None and f[1] == side]
    if not leaves:
        return None
    leaf = int(leaves[int(rng.integers(len(leaves)))])
    goals = _goals(world, task, leaf, rng)
    if not goals:
        return None
    first = goals[0].s
    start_s = 2.0 if task == "long" else max(2.0, first - float(rng.uniform(*LEAD_IN)))
    if task != "long" and first - start_s < 25.0:
        return None
    terminal = _terminal(world, leaf, goals, rng)
    if terminal is None:
        return None
    return Route(task, leaf, start_s, tuple(goals), terminal)


def _bridge_attrs(world: World, feats: list[Feature], f: Feature) -> dict:
    bridges = [g for g in feats if g.kind == "bridge"]
    return {"color": f.obj.attributes["color"], "count": f.obj.attributes["count"],
            "ordinal": 1 + [g.obj.id for g in bridges].index(f.obj.id), "bridge_id": f.obj.id}


def _goals(world: World, task: str, leaf: int, rng: np.random.Generator) -> list[SubGoal]:
    feats = [f for f in features_on(world, leaf) if f.s > LEAD_IN[0]]
    path = route_path(world, leaf)
    bridges = [f for f in feats if f.kind == "bridge"]
    if task == "bridge":
        if not bridges:
            return []
        f = bridges[int(rng.integers(len(bridges)))]
        return [SubGoal("pass_bridge", f.obj.id, f.s, neutral_opening(world, f.obj).d, _bridge_attrs(world, feats, f))]
    if task in ("left", "right"):
        multi = [f for f in bridges if f.obj.attributes["count"] >= 2]
        if not multi:
            return []
        f = multi[int(rng.integers(len(multi)))]
        opening = openings_of(world, f.obj)[0 if task == "left" else -1]
        attrs = _bridge_attrs(world, feats, f) | {"side": task}
        return [SubGoal("pass_opening", opening.id, f.s, opening.d, attrs)]
    fork = fork_on(world, leaf)
    if task in ("l-turn", "r-turn"):
        s_fork, side, sign = fork
        return [SubGoal("turn", sign.id if sign else None, s_fork, 0.0, {"direction": side})]
    # long: up to two features before the fork (or before the end), then the turn if there is one
    stages: list[SubGoal] = []
    limit = fork[0] - 20.0 if fork else path.length - 40.0
    candidates, planes = [], set()
    for f in feats:  # one feature per plane: the two gates of a reach are alternatives
        if f.s < limit and round(f.s, 3) not in planes:
            planes.add(round(f.s, 3))
            candidates.append(f)
    picks = sorted(rng.choice(len(candidates), size=min(2, len(candidates)), replace=False)) if candidates else []
    for i in picks:
        f = candidates[int(i)]
        if f.kind == "gate":
            stages.append(SubGoal("pass_gate", f.obj.id, f.s, f.obj.d, {"color": f.obj.attributes["color"]}))
        elif f.obj.attributes["count"] >= 2 and rng.random() < 0.6:
            openings = openings_of(world, f.obj)
            k = 0 if rng.random() < 0.5 else len(openings) - 1
            stages.append(SubGoal("pass_opening", openings[k].id, f.s, openings[k].d,
                                  _bridge_attrs(world, feats, f) | {"side": openings[k].attributes["side"]}))
        else:
            stages.append(SubGoal("pass_bridge", f.obj.id, f.s, neutral_opening(world, f.obj).d,
                                  _bridge_attrs(world, feats, f)))
    if fork:
        s_fork, side, sign = fork
        stages.append(SubGoal("turn", sign.id if sign else None, s_fork, 0.0, {"direction": side}))
    return stages if len(stages) >= 2 else []


def _terminal(world: World, leaf: int, goals: list[SubGoal], rng: np.random.Generator) -> Terminal | None:
    path = route_path(world, leaf)
    last = goals[-1]
    after = last.s + (40.0 if last.kind == "turn" else AFTER_GOAL)  # a turn's bend is ~30-50 m long
    end = path.length - 12.0
    if after + 15.0 > end:
        return None
    reach = after + TERMINAL_REACH + abs(last.d) / 0.45  # the terminal stage stays within reach of the last goal
    options = [p for p in Phase if p.is_terminal]
    rng.shuffle(options)
    sidle = abs(last.d) / 0.45  # metres of travel to move back to the centerline
    for kind in options:
        if kind == Phase.STOP:
            if after + 10.0 + sidle > end:
                continue
            s = float(rng.uniform(after + 10.0 + sidle, min(after + 30.0 + sidle, end)))
            fork = fork_on(world, leaf)
            if fork is not None and last.s < fork[0] < s + 10.0:
                continue  # a bare stop past a fork the instruction does not mention would be ambiguous
            xy = path.point_at(s, 0.0)
            return Terminal(Phase.STOP, None, (float(xy[0]), float(xy[1])), s)
        if kind == Phase.STOP_BEFORE:
            ahead = [f for f in features_on(world, leaf) if after + 20.0 + sidle < f.s < min(end, reach + 20.0)]
            if ahead:
                f = ahead[0]
                s = f.s - float(rng.uniform(5.0, 8.0))
                xy = path.point_at(s, 0.0)
                return Terminal(kind, f.obj.id, (float(xy[0]), float(xy[1])), s, plane_s=f.s)
        if kind == Phase.STOP_NEAR:
            marks = [m for m in landmarks_on(world, leaf)  # room to sidle over to its side of the channel
                     if after + 10.0 + abs(m.d - last.d) / 0.45 < m.s < min(end, reach + abs(m.d) / 0.45)]
            if marks:
                m = marks[int(rng.integers(len(marks)))]
                return Terminal(kind, m.obj.id, m.stop_xy, m.s, anchor=m.anchor)
    return None
