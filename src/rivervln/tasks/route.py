"""Routes: an ordered list of sub-goals on a world plus a terminal condition.

A route follows the channel from the trunk to one leaf branch; its **route path** is that centerline
as one :class:`~rivervln.world.Branch`, so every sub-goal and the stop have an along-track position s
(m) on it. The terminal conditions here are the ones the closed-loop evaluator reuses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import shapely

from rivervln.errors import RiverVLNError
from rivervln.tasks.plan import Phase
from rivervln.world import Branch, World
from rivervln.world.categories import IN_WATER_CATEGORIES
from rivervln.world.footprints import footprint

TASK_FAMILIES = ("long", "bridge", "left", "right", "l-turn", "r-turn")
GOAL_KINDS = ("pass_opening", "pass_bridge", "pass_gate", "turn")
TERMINAL_KINDS = tuple(p for p in Phase if p.is_terminal)  # a terminal's kind is its phase
REST_SPEED = 0.15  # m/s, "at rest"
STOP_BEFORE_RANGE = (3.0, 10.0)  # m short of the target's plane
STOP_NEAR_RADIUS = 5.0  # m from the target (or the bank point nearest a bank landmark)
STOP_AFTER_TOLERANCE = 12.0  # m around a bare stop's point along the route
ROUTE_LIMIT = 1e6  # m: the largest along-route position or offset a route may name (worlds span at most 200 km)


class RouteFormatError(RiverVLNError, ValueError):
    """A route read from a file does not follow ``Route.to_dict()``'s shape, or names what its world lacks."""


def route_path(world: World, leaf: int) -> Branch:
    """The centerline from the trunk's start to the end of ``leaf``, with its widths, as one Branch."""
    ids = world.lineage(leaf)
    pts = [world.branch(ids[0]).points]
    widths = [world.branch(ids[0]).widths]
    for i in ids[1:]:
        b = world.branch(i)
        pts.append(b.points[1:])
        widths.append(b.widths[1:])
    return Branch(-1, None, None, np.concatenate(pts), np.concatenate(widths))


def branch_offsets(world: World, leaf: int) -> dict[int, float]:
    """Along-route s (m) at which each branch of the lineage starts."""
    out, s = {}, 0.0
    for i in world.lineage(leaf):
        out[i] = s
        s += world.branch(i).length
    return out


@dataclass(frozen=True)
class SubGoal:
    """One instruction-critical stage.

    kind: pass_opening (target = a bridge_opening), pass_bridge (a bridge; any opening), pass_gate (a
    light_gate), turn (at a fork; target = the direction sign, ``attributes["direction"]``).
    s: along-route position (m) of its plane (bridge/gate) or of the fork's junction (turn).
    d: lateral offset (m, + left) the expert passes at.
    """

    kind: str
    target_id: int | None
    s: float
    d: float
    attributes: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"kind": self.kind, "target_id": self.target_id, "s": self.s, "d": self.d,
                "attributes": dict(self.attributes)}


@dataclass(frozen=True)
class Terminal:
    """The terminal condition. ``point`` is the stop point the expert aims at (world frame, m);
    ``anchor`` is what "near" is measured to (the target, or the bank point nearest a bank landmark);
    ``plane_s`` is the along-route position of the target's plane for stop-before-target."""

    kind: str
    target_id: int | None
    point: tuple[float, float]
    s: float
    anchor: tuple[float, float] | None = None
    plane_s: float | None = None

    def to_dict(self) -> dict:
        return {"kind": self.kind, "target_id": self.target_id, "point": list(self.point), "s": self.s,
                "anchor": list(self.anchor) if self.anchor else None, "plane_s": self.plane_s}


@dataclass(frozen=True)
class Route:
    """A task instance on a world: ``task`` family, the ``leaf`` branch it ends on, where it starts
    (along-route ``start_s``), its sub-goals in order, and its terminal condition."""

    task: str
    leaf: int
    start_s: float
    subgoals: tuple[SubGoal, ...]
    terminal: Terminal

    def to_dict(self) -> dict:
        return {"task": self.task, "leaf": self.leaf, "start_s": self.start_s,
                "subgoals": [g.to_dict() for g in self.subgoals], "terminal": self.terminal.to_dict()}

    @classmethod
    def from_dict(cls, data: dict) -> Route:
        """A route from its JSON (``to_dict()``'s), every key checked: :class:`RouteFormatError` naming the
        first that is missing, unknown or of the wrong kind (a number not finite, a kind not known)."""
        data = _fields(data, "route", {"task", "leaf", "start_s", "subgoals", "terminal"})
        if data["task"] not in TASK_FAMILIES:
            raise RouteFormatError(f"route.task {data['task']!r:.40} is not one of {list(TASK_FAMILIES)}")
        if not isinstance(data["subgoals"], list):
            raise RouteFormatError("route.subgoals must be a list of sub-goal objects")
        goals = tuple(_subgoal(g, f"route.subgoals[{i}]") for i, g in enumerate(data["subgoals"]))
        return cls(data["task"], _whole(data["leaf"], "route.leaf"), _along(data["start_s"], "route.start_s"),
                   goals, _terminal(data["terminal"]))

    def check_world(self, world: World) -> None:
        """That the route's leaf and targets are the world's (:class:`RouteFormatError` otherwise): a
        route read from a file against the world it names."""
        branches = {b.id for b in world.branches}
        if self.leaf not in branches:
            raise RouteFormatError(f"route.leaf {self.leaf} is no branch of world {world.seed} ({sorted(branches)})")
        targets = [(f"route.subgoals[{i}].target_id", g.target_id) for i, g in enumerate(self.subgoals)]
        for where, oid in [*targets, ("route.terminal.target_id", self.terminal.target_id)]:
            try:
                _ = oid is None or world.object(oid)
            except KeyError:
                raise RouteFormatError(f"{where} {oid} is no object of world {world.seed}") from None
        t = self.terminal
        if t.kind == Phase.STOP_NEAR and t.anchor is None \
                and world.object(t.target_id).category not in IN_WATER_CATEGORIES:
            raise RouteFormatError("route.terminal: a stop beside a bank landmark needs its 'anchor' (the bank point)")


def _fields(data, where: str, keys: set[str], optional: frozenset = frozenset()) -> dict:
    if not isinstance(data, dict):
        raise RouteFormatError(f"{where} must be an object with {sorted(keys)}; got {type(data).__name__}")
    missing, unknown = sorted(keys - set(data) - optional), sorted(set(data) - keys)
    if missing or unknown:
        raise RouteFormatError(f"{where} " + (f"lacks {missing}" if missing else f"has unknown key(s) {unknown}"))
    return data


def _number(value, where: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
        raise RouteFormatError(f"{where} must be a finite number in [{low:g}, {high:g}]; got {value!r:.40}")
    return float(value)


def _along(value, where: str) -> float:
    return _number(value, where, -ROUTE_LIMIT, ROUTE_LIMIT)


def _whole(value, where: str, optional: bool = False) -> int | None:
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**31:
        raise RouteFormatError(f"{where} must be a whole number in [0, 2**31){' or null' if optional else ''}; "
                               f"got {value!r:.40}")
    return value


def _point(value, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise RouteFormatError(f"{where} must be a list of 2 finite numbers; got {value!r:.60}")
    return (_along(value[0], where), _along(value[1], where))


def _subgoal(g, where: str) -> SubGoal:
    g = _fields(g, where, {"kind", "target_id", "s", "d", "attributes"})
    if g["kind"] not in GOAL_KINDS:
        raise RouteFormatError(f"{where}.kind {g['kind']!r:.40} is not one of {list(GOAL_KINDS)}")
    if not isinstance(g["attributes"], dict):
        raise RouteFormatError(f"{where}.attributes must be an object")
    return SubGoal(g["kind"], _whole(g["target_id"], f"{where}.target_id", True), _along(g["s"], f"{where}.s"),
                   _along(g["d"], f"{where}.d"), dict(g["attributes"]))


def _terminal(t) -> Terminal:
    where = "route.terminal"
    t = _fields(t, where, {"kind", "target_id", "point", "s", "anchor", "plane_s"}, frozenset({"anchor", "plane_s"}))
    if t["kind"] not in TERMINAL_KINDS:
        raise RouteFormatError(f"{where}.kind {t['kind']!r:.40} is not one of {[str(k) for k in TERMINAL_KINDS]}")
    target = _whole(t["target_id"], f"{where}.target_id", True)
    anchor = None if t.get("anchor") is None else _point(t["anchor"], f"{where}.anchor")
    plane_s = None if t.get("plane_s") is None else _along(t["plane_s"], f"{where}.plane_s")
    if t["kind"] != Phase.STOP and target is None:
        raise RouteFormatError(f"{where}: a {t['kind']} terminal needs its target_id")
    if t["kind"] == Phase.STOP_BEFORE and plane_s is None:
        raise RouteFormatError(f"{where}: a {t['kind']} terminal needs its plane_s")
    return Terminal(t["kind"], target, _point(t["point"], f"{where}.point"), _along(t["s"], f"{where}.s"),
                    anchor, plane_s)


class RouteGeometry:
    """A route bound to its world: the route path and the terminal checks."""

    def __init__(self, world: World, route: Route):
        self.world = world
        self.route = route

    @cached_property
    def path(self) -> Branch:
        return route_path(self.world, self.route.leaf)

    def start_pose(self) -> np.ndarray:
        return self.path.pose_at(self.route.start_s)

    def along(self, xy) -> float:
        """Along-route s (m) of a world point."""
        s, _ = self.path.project(np.asarray(xy, float).reshape(1, 2))
        return float(s[0])

    def in_terminal_zone(self, xy) -> bool:
        """Whether a world point satisfies the route's terminal position condition (speed aside)."""
        t = self.route.terminal
        p = np.asarray(xy, float)
        if t.kind == Phase.STOP_NEAR:
            return self.near_distance(p) <= STOP_NEAR_RADIUS
        s = self.along(p)
        if t.kind == Phase.STOP_BEFORE:
            short = t.plane_s - s
            return STOP_BEFORE_RANGE[0] <= short <= STOP_BEFORE_RANGE[1]
        last = max([g.s for g in self.route.subgoals], default=self.route.start_s)
        return s > last and abs(s - t.s) <= STOP_AFTER_TOLERANCE

    def near_distance(self, xy) -> float:
        """For stop-near-target: distance (m) to the bank point nearest a bank landmark, or to the
        footprint of a target in the water."""
        t = self.route.terminal
        target = self.world.object(t.target_id)
        if target.category in IN_WATER_CATEGORIES:
            return float(shapely.distance(shapely.Point(*xy), footprint(target)))
        return math.dist(xy, t.anchor)

    def terminal_satisfied(self, x: float, y: float, speed: float) -> bool:
        """The terminal condition: in the zone and at rest (speed below REST_SPEED)."""
        return speed < REST_SPEED and self.in_terminal_zone((x, y))
