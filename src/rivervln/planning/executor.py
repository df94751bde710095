"""The execution policy of the receding-horizon loop (paper §III-D): six increments -> a path to track.

From the anchor pose (the newest observation's, world frame) the increments become world waypoints;
the safety planner plans a free path to W3, and W4..W6 stay on as look-ahead while they are free (a
look-ahead point reached only around an obstacle's inflation is reached by a short A* detour).

The vessel slows into a stop point and keeps station there (a *stop*):
- in a stop phase (the agent's :class:`~rivervln.planning.terminal.TerminalIntent`): at the point its
  :class:`~rivervln.planning.terminal.StopGoal` keeps (from the target's fix, a bare stop's expected
  distance down the channel, or the prediction; a point from the prediction only moves nearer);
- for an agent that tracks no phase, once the vessel has travelled ``stop_after`` m (it starts at rest,
  like the data), where the predicted six-waypoint path is shorter than ``stop_length`` m or comes to
  rest within the horizon (its last increment under ``REST_STEP`` m); an agent that tracks its phase
  stops only in its stop phase (a short prediction elsewhere is continued down the channel);
- when the prediction runs into an obstacle (*blocked*).
A stop ends only where the bow keeps clear (:meth:`SafetyPlanner.stop_short`). The first two are
*terminal* stops: once the vessel is at rest in one, the loop holds it there for good
(:attr:`Execution.terminal`); a blocked stop is not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rivervln.geometry import accumulate_increments, body_to_world_points, path_length, wrap_angle
from rivervln.planning.safety_planner import SafetyPlanner
from rivervln.planning.terminal import NO_STOP, RESTING_LENGTH, StopGoal, TerminalIntent

REST_STEP = 0.2  # m; a prediction whose last increment is shorter than this comes to rest: a stop
EXTENDED_LENGTH = 6.0  # m a path not meant to stop is extended to: about a six-waypoint prediction at cruise
STOP_DECEL = 0.5  # m/s^2 the closed loop's planned deceleration into a stop (the Otter stops from 2 m/s within 1 m)


@dataclass(frozen=True)
class Execution:
    """``path`` (N, 2) world frame for the path follower; ``stop`` whether to come to rest at its end;
    ``terminal`` whether that stop is the episode's last (a stop phase's, or the prediction's own; not
    a blocked one); ``record`` what the episode record keeps of the decision."""

    path: np.ndarray
    stop: bool
    record: dict
    terminal: bool = False


class Executor:
    """One episode's executor on ``planner``'s map (it keeps the stop phase's stop point between
    decisions). ``decel`` m/s² the path follower's planned deceleration; ``chart`` the map's channels
    (:class:`~rivervln.world.chart.ForkChart`: headings for stop-before-target, bank points for
    stop-near-target, points down the channel for a bare stop; None: none of them)."""

    def __init__(self, planner: SafetyPlanner, stop_length: float = 1.5, stop_after: float = 10.0,
                 decel: float = STOP_DECEL, chart=None):
        self.planner, self.stop_length, self.stop_after = planner, float(stop_length), float(stop_after)
        self.goal = StopGoal(planner, decel, chart)

    def execute(self, here_xy, yaw: float, anchor_pose, increments: np.ndarray,
                terminal: TerminalIntent = NO_STOP, odometer: float = 0.0, speed: float = 0.0) -> Execution:
        """``increments`` (K >= 3, 3) body-frame from ``anchor_pose``; ``here_xy``/``yaw``/``speed`` the
        vessel now (m, rad, m/s); ``terminal`` the agent's stop phase; ``odometer`` m travelled in the
        episode."""
        planner = self.planner
        waypoints, world_wp = _waypoints(anchor_pose, increments)
        here = np.asarray(here_xy, float)
        stub = hold_path(here, yaw)
        inc = np.asarray(increments, float)
        length = path_length(np.vstack([[0.0, 0.0], waypoints[:, :2]]))
        resting = float(np.hypot(*inc[-1, :2])) < REST_STEP
        short = length < self.stop_length or resting
        own_stop = not terminal.phase_aware and short and odometer >= self.stop_after
        plan = planner.plan(here, world_wp)
        path, blocked, goal = plan.points, not plan.found, None
        if plan.found:
            path, blocked = self._look_ahead(path, world_wp, plan.goal_moved)
            if terminal.stopping or own_stop or blocked:  # ... only where the bow keeps clear
                path = planner.stop_short(path)
            if terminal.stop_in is not None and terminal.stop_in > path_length(path):
                path = self._extend(path, min(terminal.stop_in, EXTENDED_LENGTH))  # the stop is further: keep going
            elif terminal.phase_aware and not terminal.stopping and not blocked:
                path = self._extend(path, EXTENDED_LENGTH)  # not a stop phase: a prediction at rest is no stop
            if terminal.stopping:
                goal = self.goal.update(terminal, (here[0], here[1], yaw), speed, path,
                                        resting or length < RESTING_LENGTH)
                if goal is not None:
                    path, blocked = self._to_goal(here, path, goal)
            if path_length(path) < 0.05 or (blocked and not planner.is_free(here[None])[0]):
                path = stub  # blocked inside an obstacle's inflation: stop on this heading, no swing of the hull
        else:
            path = stub
        stop = blocked or own_stop or terminal.stopping
        record = {"anchor": np.round(anchor_pose, 4).tolist(), "waypoints": np.round(world_wp, 3).tolist(),
                  "path": np.round(path, 3).tolist(), "stop": bool(stop), "goal_moved": bool(plan.goal_moved),
                  "found": bool(plan.found)}
        if terminal.stopping:
            record["terminal"] = {**terminal.to_dict(), "goal": None if goal is None else np.round(goal, 3).tolist(),
                                  "source": self.goal.source if goal is not None else None}
        return Execution(path, bool(stop), record, terminal=bool(own_stop or goal is not None))

    @staticmethod
    def held(anchor_pose, increments: np.ndarray, hold_xy) -> dict:
        """The record of a decision after the terminal stop, in the executed decisions' shape: the
        prediction is kept, nothing of it is executed and the vessel holds ``hold_xy``."""
        hold = np.round(np.asarray(hold_xy, float), 3).tolist()
        return {"anchor": np.round(anchor_pose, 4).tolist(),
                "waypoints": np.round(_waypoints(anchor_pose, increments)[1], 3).tolist(),
                "path": [hold, hold], "stop": True, "goal_moved": False, "found": True, "final": True, "hold": hold}

    def _look_ahead(self, path: np.ndarray, world_wp: np.ndarray, goal_moved: bool) -> tuple[np.ndarray, bool]:
        """W4..W6 appended to the free path to W3 while they are free (or reached by a short detour);
        blocked when the prediction runs into an obstacle (W3 inside an obstacle's inflation, or a
        look-ahead point beyond reach)."""
        planner, blocked = self.planner, goal_moved
        for p in ([] if blocked else world_wp[3:]):
            if planner.segment_free(path[-1], p):
                path = np.vstack([path, p])
                continue
            detour = planner.plan(path[-1], np.array([path[-1], p, p]))  # a free look-ahead behind a corner
            if not detour.found or detour.goal_moved:
                blocked = True
                break
            path = np.vstack([path, detour.points[1:]])
        return path, blocked

    def _extend(self, path: np.ndarray, length: float) -> np.ndarray:
        """``path`` continued down the channel (the chart's heading at its end) to ``length`` m, as far as
        the extension stays free and the vessel may stop at its end."""
        missing = length - path_length(path)
        if missing <= 0.05 or self.goal.chart is None:
            return path
        h = self.goal.chart.heading_at(path[-1])
        end = path[-1] + missing * np.array([math.cos(h), math.sin(h)])
        if not self.planner.segment_free(path[-1], end):
            return path
        return self.planner.stop_short(np.vstack([path, end]))

    def _to_goal(self, here: np.ndarray, path: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, bool]:
        """The path to the stop point: the predicted path cut there when the point lies on it, else a
        safety-planner path (blocked: none found, stop where the vessel is)."""
        if self.goal.source in ("distance", "prediction"):
            on_path, s = _nearest_on(path, goal)
            if math.dist(on_path, goal) < 0.05:
                arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
                cut = path[arc < s - 1e-6]
                return np.vstack([cut, goal[None]]) if len(cut) else np.vstack([here, goal]), False
        planned = self.planner.plan(here, np.array([goal, goal, goal]))
        if not planned.found:
            return np.vstack([here, here]), True
        return planned.points, False


HOLD_ACROSS = math.radians(10)  # rad off the channel's heading beyond which a final stop is held on that heading


def final_hold_yaw(yaw: float, channel_heading: float) -> float:
    """The heading (rad) a final stop is held on: the vessel's own ``yaw`` where it came to rest within
    ``HOLD_ACROSS`` of the channel's axis (bow downstream or upstream), else the nearer of the axis's
    two headings (the hull has no lateral thrust: a current across it carries it off the point, one
    along it the thrusters hold; the nearer of the two keeps the turn in place under 90°). Measured: a
    stop 40° across the channel beside a moored boat drifts 5.53 m in 60 s on its own heading, 0.26 m
    once turned onto the channel's; a 157° turn onto the downstream heading moves the vessel 1.5 m."""
    off = wrap_angle(float(yaw) - channel_heading)
    axis = channel_heading if abs(off) <= math.pi / 2 else wrap_angle(channel_heading + math.pi)
    return float(yaw) if abs(wrap_angle(float(yaw) - axis)) <= HOLD_ACROSS else float(axis)


def hold_path(xy, yaw: float) -> np.ndarray:
    """A 5 cm path at world point ``xy`` along heading ``yaw`` (rad): for the follower, stop and hold
    there on that heading (the loop's blocked and final stops, the shield's holds)."""
    xy = np.asarray(xy, float)
    return np.vstack([xy, xy + 0.05 * np.array([math.cos(yaw), math.sin(yaw)])])


def _waypoints(anchor_pose, increments) -> tuple[np.ndarray, np.ndarray]:
    """The increments' accumulated waypoints (K, 3) in the anchor's frame and their (K, 2) world points."""
    waypoints = accumulate_increments(np.asarray(increments, float)[None], np)[0]
    return waypoints, body_to_world_points(anchor_pose, waypoints[:, :2])


def _nearest_on(path: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float]:
    """The point of polyline ``path`` nearest ``p`` and its arc length along the path (m)."""
    best, best_s, s0 = np.asarray(path[0], float), 0.0, 0.0
    best_d = math.inf
    for a, b in zip(path[:-1], path[1:], strict=True):
        ab = b - a
        L = float(np.hypot(*ab))
        t = 0.0 if L < 1e-9 else float(np.clip((p - a) @ ab / (L * L), 0.0, 1.0))
        q = a + t * ab
        d = float(np.hypot(*(p - q)))
        if d < best_d:
            best, best_d, best_s = q, d, s0 + t * L
        s0 += L
    return best, best_s
