"""The execution policy of the receding-horizon loop (paper §III-D): six increments -> a path to track.

From the anchor pose (the newest observation's, world frame) the increments become world waypoints;
the safety planner plans a free path to W3, and W4..W6 stay on as look-ahead while they are free (a
look-ahead point reached only around an obstacle's inflation is reached by a short A* detour). The
vessel slows into the end of the free part and keeps station (a *stop*) when the agent is in a stop
phase; once the vessel has travelled ``stop_after`` m (it starts at rest, like the data), when the
predicted six-waypoint path is shorter than ``stop_length`` m or comes to rest within the horizon (its
last increment under ``REST_STEP`` m); or when the prediction runs into an obstacle. A stop ends only
where the bow keeps clear (:meth:`SafetyPlanner.stop_short`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rivervln.geometry import accumulate_increments, body_to_world_points, path_length
from rivervln.planning.safety_planner import SafetyPlanner

REST_STEP = 0.2  # m; a prediction whose last increment is shorter than this comes to rest: a stop


@dataclass(frozen=True)
class Execution:
    """``path`` (N, 2) world frame for the path follower; ``stop`` whether to come to rest at its end;
    ``record`` what the episode record keeps of the decision."""

    path: np.ndarray
    stop: bool
    record: dict


class Executor:
    def __init__(self, planner: SafetyPlanner, stop_length: float = 1.5, stop_after: float = 10.0):
        self.planner, self.stop_length, self.stop_after = planner, float(stop_length), float(stop_after)

    def execute(self, here_xy, yaw: float, anchor_pose, increments: np.ndarray, stop_phase: bool,
                odometer: float) -> Execution:
        """``increments`` (K >= 3, 3) body-frame from ``anchor_pose``; ``here_xy``/``yaw`` the vessel now;
        ``odometer`` m travelled in the episode."""
        planner = self.planner
        waypoints = accumulate_increments(np.asarray(increments, float)[None], np)[0]  # (K, 3), anchor frame
        world_wp = body_to_world_points(anchor_pose, waypoints[:, :2])
        here = np.asarray(here_xy, float)
        stub = np.vstack([here, here + 0.05 * np.array([math.cos(yaw), math.sin(yaw)])])
        inc = np.asarray(increments, float)
        short = (path_length(np.vstack([[0.0, 0.0], waypoints[:, :2]])) < self.stop_length
                 or float(np.hypot(*inc[-1, :2])) < REST_STEP)
        stop = stop_phase or (short and odometer >= self.stop_after)
        plan = planner.plan(here, world_wp)
        path = plan.points
        if not plan.found:
            path, stop = stub, True
        else:
            blocked = plan.goal_moved
            for p in ([] if blocked else world_wp[3:]):
                if planner.segment_free(path[-1], p):
                    path = np.vstack([path, p])
                    continue
                detour = planner.plan(path[-1], np.array([path[-1], p, p]))  # a free look-ahead behind a corner
                if not detour.found or detour.goal_moved:
                    blocked = True
                    break
                path = np.vstack([path, detour.points[1:]])
            stop = stop or blocked  # the prediction runs into an obstacle: slow into its free part
            if stop:  # ... and only where the bow keeps clear
                path = planner.stop_short(path)
            if path_length(path) < 0.05:
                path = stub
        record = {"anchor": np.round(anchor_pose, 4).tolist(), "waypoints": np.round(world_wp, 3).tolist(),
                  "path": np.round(path, 3).tolist(), "stop": bool(stop), "goal_moved": bool(plan.goal_moved),
                  "found": bool(plan.found)}
        return Execution(path, bool(stop), record)
