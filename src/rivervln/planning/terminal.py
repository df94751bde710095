"""The terminal maneuver: the semantic layer says when and near what to stop; this brings the vessel
to rest there and keeps it there (DESIGN.md §8).

:class:`TerminalIntent` is what the agent's report says about the stop: the stop phase it is in, a
fix of the stop's target (world frame, from bearings and odometry; never the ground truth) and, for a
bare stop, the metres of travel it expects are left. :class:`StopGoal` turns that into a stop point
on the chart the safety planner already reads:

- stop-near-target with a fix: the point nearest the target where the vessel may come to rest (free
  of the inflated obstacles with the stop clearance to spare) that is still ahead of the bow by the
  braking distance; for a landmark on land the target is the chart's bank point beside it (the fix
  projected onto the channel whose bank is nearest, out to that bank; a fix inside the channel, the fix
  itself), for a target the agent's plan says stands in the water the point ``BESIDE`` m across the
  channel from the fix toward the centreline, so the goal lies abreast of it on its open side, not in
  line with it (where the current would set the hull onto it) nor between it and the bank. It follows
  the fix as new sightings refine it.
- stop-before-target with a fix: the point ``STOP_BEFORE_MARGIN`` m short of the target along the
  channel's downstream heading, on the vessel's own line, snapped to the nearest point it may stop at.
- a bare stop with an expected distance: on a chart, the point that far down the channel on the
  vessel's own line (its lateral offset; no turn into the stop, whose sway the hull could not stop),
  snapped like the others, from the first decision of the phase; without one, the point that far
  along the predicted path, once it lies within the path's reach (earlier the vessel keeps going on
  the prediction).
- otherwise: the end of the stop-shortened predicted path, once the prediction itself comes to rest
  (shorter than ``RESTING_LENGTH`` m, or its last step under the executor's rest step); until then the
  vessel brakes into the end of each new prediction.

A stop point from the prediction or the distance along it only ever moves nearer (the prediction of
each new decision must not run the stop point ahead of the boat); one from the chart follows the
agent's estimate, which is fixed to the chart once the stage before the stop is placed.

Frames: world REP-103 (x, y m; yaw rad counter-clockwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rivervln.geometry import path_length, world_to_body_points
from rivervln.planning.safety_planner import SafetyPlanner
from rivervln.tasks.plan import Phase
from rivervln.tasks.route import STOP_BEFORE_RANGE

STOP_BEFORE_MARGIN = sum(STOP_BEFORE_RANGE) / 2  # m short of the target's plane: the middle of the zone
GOAL_SEARCH = 12.0  # m around the target searched for a point to stop at
BRAKE_MARGIN = 0.5  # m added to the braking distance a goal must lie ahead of the bow
BESIDE = 3.5  # m across the channel from a target in the water to the point beside it (the expert's 2.5 m
# off the edge of a moored boat's 2.2 m beam); a goal in line with it lies where the current sets the hull onto it
RESTING_LENGTH = 4.0  # m; a six-waypoint prediction shorter than this decelerates: it says where to stop


@dataclass(frozen=True)
class TerminalIntent:
    """The agent's stop, as the executor reads it.

    ``phase``: the stop phase the agent is in (``stop``, ``stop-before-target``, ``stop-near-target``),
    None outside one. ``target_xy``: its fix of the stop's target (world x, y m), None without one.
    ``stop_in``: for a bare stop, the metres down the channel it expects are left to the stop point
    (None: no estimate). ``phase_aware``: the agent tracks its phase at all, so only its stop phase stops the
    vessel (a prediction that comes to rest elsewhere is not a stop); an agent without a phase stops
    where its prediction comes to rest. ``in_water``: its plan names a target that stands in the water
    (a moored boat, a buoy, a dock), so the stop lies abreast of it, not at a bank."""

    phase: str | None = None
    target_xy: tuple[float, float] | None = None
    stop_in: float | None = None
    phase_aware: bool = False
    in_water: bool = False

    @property
    def stopping(self) -> bool:
        return self.phase is not None

    def to_dict(self) -> dict:
        return {"phase": self.phase,
                "target_xy": None if self.target_xy is None else [round(float(v), 3) for v in self.target_xy],
                "stop_in": None if self.stop_in is None else round(float(self.stop_in), 3),
                "phase_aware": self.phase_aware, "in_water": self.in_water}


NO_STOP = TerminalIntent()


class StopGoal:
    """The stop point of one episode's stop phase on ``planner``'s map, kept between decisions.

    ``decel`` (m/s²) is the deceleration the path follower plans with (the braking distance is
    u² / (2 decel)); ``chart`` the map's channels (:class:`~rivervln.world.chart.ForkChart`): their
    downstream heading for stop-before-target, the bank point beside a landmark for stop-near-target
    and the point down the channel for a bare stop (None: the vessel's own heading, the point nearest
    the fix itself, the predicted path)."""

    def __init__(self, planner: SafetyPlanner, decel: float, chart=None):
        self.planner, self.decel, self.chart = planner, float(decel), chart
        self.point: np.ndarray | None = None
        self.source: str | None = None  # "fix", "channel", "distance" or "prediction": where it came from

    def update(self, intent: TerminalIntent, pose, speed: float, predicted: np.ndarray,
               resting: bool) -> np.ndarray | None:
        """The stop point (world x, y) after this decision, or None while there is none yet (a bare
        stop still further ahead than the prediction reaches, a prediction not yet at rest). ``pose``
        the vessel (x, y, yaw), ``speed`` m/s, ``predicted`` (N, 2) the stop-shortened free path from
        the vessel (world), ``resting`` whether the prediction itself comes to rest."""
        pose = np.asarray(pose, float)
        ahead = speed * speed / (2.0 * self.decel) + BRAKE_MARGIN
        if intent.target_xy is not None and intent.phase in (Phase.STOP_NEAR, Phase.STOP_BEFORE):
            goal = self._fix_goal(intent, pose, ahead)
            if goal is not None:
                self.point, self.source = goal, "fix"
                return self.point
        if self.source == "fix":
            return self.point  # the fix's goal stands until a better fix moves it
        if intent.phase == Phase.STOP and intent.stop_in is not None and self.chart is not None:
            goal = self._nearest_stop(self.chart.down_channel(pose[:2], intent.stop_in), pose, ahead)
            if goal is not None:
                self.point, self.source = goal, "channel"
                return self.point
        if intent.phase == Phase.STOP and intent.stop_in is not None:
            length = path_length(predicted)
            if max(intent.stop_in, ahead) > length and self.point is None:
                return None  # not within reach yet: keep going on the prediction
            candidate, source = _along(predicted, max(intent.stop_in, min(ahead, length))), "distance"
        elif resting or self.point is not None:
            candidate, source = np.asarray(predicted, float)[-1], "prediction"
        else:
            return None
        if self.point is None or _dist(candidate, pose) < _dist(self.point, pose):
            self.point, self.source = candidate, source
        return self.point

    def _fix_goal(self, intent: TerminalIntent, pose: np.ndarray, ahead: float) -> np.ndarray | None:
        target = np.asarray(intent.target_xy, float)
        if intent.phase == Phase.STOP_BEFORE:
            h = self.chart.heading_at(target) if self.chart is not None else float(pose[2])
            t = np.array([math.cos(h), math.sin(h)])
            n = np.array([-t[1], t[0]])
            target = target - STOP_BEFORE_MARGIN * t + float((pose[:2] - target) @ n) * n
        elif self.chart is not None:
            bank = None if intent.in_water else self.chart.bank_point(target)
            if intent.in_water:
                target = self.chart.beside(target, BESIDE)
            elif bank is not None:
                target = np.asarray(bank, float)
        return self._nearest_stop(target, pose, ahead)

    def _nearest_stop(self, target: np.ndarray, pose: np.ndarray, ahead: float) -> np.ndarray | None:
        """The point nearest ``target`` where the vessel may stop, at least ``ahead`` m before the bow."""
        grid, res = self.planner.grid, self.planner.config.resolution
        (r0, c0), (r1, c1) = grid.world_to_cell(target - GOAL_SEARCH), grid.world_to_cell(target + GOAL_SEARCH)
        rows, cols = self.planner.room.shape
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, rows - 1), min(c1, cols - 1)
        if r1 < r0 or c1 < c0:
            return None
        rr, cc = np.mgrid[r0:r1 + 1, c0:c1 + 1]
        ok = self.planner.room[rr, cc] >= self.planner.config.stop_clearance + res / 2
        pts = grid.cell_to_world(np.stack([rr[ok], cc[ok]], -1))
        if not len(pts):
            return None
        forward = world_to_body_points(pose, pts)[:, 0]
        pts = pts[forward >= ahead]
        if not len(pts):
            return None
        return pts[np.argmin(np.linalg.norm(pts - target, axis=1))]


def _along(path: np.ndarray, s: float) -> np.ndarray:
    """The point ``s`` m along a polyline (its end beyond its length)."""
    path = np.asarray(path, float)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    if s >= arc[-1]:
        return path[-1]
    k = int(np.searchsorted(arc, s, side="right")) - 1
    t = (s - arc[k]) / max(seg[k], 1e-9)
    return path[k] + t * (path[k + 1] - path[k])


def _dist(point, pose) -> float:
    return float(math.hypot(point[0] - pose[0], point[1] - pose[1]))
