"""Guidance: line-of-sight path following with look-ahead, a stopping speed profile, station keeping.

Frames: the path is a world-frame polyline (m). The guidance law steers toward the point one
look-ahead distance ahead of the vessel's projection on the path (look-ahead-based LOS, Fossen 2021
§12.4), turns the heading error into a yaw-rate reference, and plans the surge speed so the vessel
decelerates with reverse thrust into the path's end and then holds station there.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from rivervln.geometry import wrap_angle
from rivervln.vessel.control import ControllerConfig, SpeedYawController
from rivervln.vessel.dynamics import Catamaran, ThrusterCommand, VesselState

HOLD_DISTANCE = 2.5  # m, beyond this the hold mode steers back toward the point
SEARCH_AHEAD = 3.0  # m of path searched ahead of the last projection each tick (>> 0.1 m per tick)


class PathFollower:
    """Follows ``path_world`` (N, 2) at up to ``speed`` m/s; stops and holds at its end if asked."""

    def __init__(self, vessel: Catamaran, path_world, config: ControllerConfig | None = None,
                 speed: float | None = None, stop_at_end: bool = True):
        self.config = config or ControllerConfig()
        self.loops = SpeedYawController(vessel, self.config)
        self.cruise = min(self.config.max_speed, speed if speed is not None else self.config.max_speed)
        self.speed = self.cruise
        self._u_ref = 0.0
        self.retarget(path_world, stop_at_end)

    def copy(self) -> PathFollower:
        """An independent follower in the same state (its path, speed reference and integrators), on
        the same vessel model: for simulating ahead without touching this one."""
        twin = copy.copy(self)
        twin.loops = copy.copy(self.loops)
        return twin

    def retarget(self, path_world, stop_at_end: bool = True, speed: float | None = None) -> None:
        """Follow a new path from here on, keeping the speed reference and the loops' integrators
        (the receding-horizon loop hands over a new path every decision); ``speed`` m/s caps this
        path (None: the follower's cruise speed)."""
        pts = np.asarray(path_world, float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ValueError(f"a path needs at least two (x, y) points; got shape {pts.shape}")
        keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-6])
        pts = pts[keep]
        if len(pts) < 2:
            raise ValueError("a path needs two distinct points")
        self.speed = self.cruise if speed is None else min(self.cruise, float(speed))
        self.points = pts.tolist()
        self.s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))]).tolist()
        self.length = self.s[-1]
        self.stop_at_end = stop_at_end
        end = pts[-1] - pts[-2]
        self.final_heading = math.atan2(end[1], end[0])
        self._seg = 0
        self.holding = False
        self.along = 0.0
        self.cross_track = 0.0

    @property
    def remaining(self) -> float:
        return self.length - self.along

    def arrived(self, state: VesselState) -> bool:
        """True once the vessel is holding at the end of the path and nearly at rest."""
        return self.holding and state.speed < 0.1 and abs(state.r) < 0.1

    def _project(self, x: float, y: float) -> None:
        best, best_k, best_t = math.inf, self._seg, 0.0
        pts, arc = self.points, self.s
        horizon = self.along + SEARCH_AHEAD
        for k in range(max(0, self._seg - 2), len(pts) - 1):
            if k > self._seg + 1 and arc[k] > horizon:
                break
            ax, ay = pts[k]
            bx, by = pts[k + 1]
            dx, dy = bx - ax, by - ay
            len2 = dx * dx + dy * dy
            t = ((x - ax) * dx + (y - ay) * dy) / len2
            if t < 0.0:
                t = 0.0
            elif t > 1.0:
                t = 1.0
            px, py = ax + t * dx - x, ay + t * dy - y
            d2 = px * px + py * py
            if d2 < best:
                best, best_k, best_t = d2, k, t
        self._seg = best_k
        ax, ay = pts[best_k]
        bx, by = pts[best_k + 1]
        seg_len = math.hypot(bx - ax, by - ay)
        self.along = self.s[best_k] + best_t * seg_len
        cross = (bx - ax) * (y - ay) - (by - ay) * (x - ax)
        self.cross_track = math.copysign(math.sqrt(best), cross)

    def _point_at(self, s: float) -> tuple[float, float]:
        s = min(max(s, 0.0), self.length)
        k = self._seg
        while k < len(self.s) - 2 and self.s[k + 1] < s:
            k += 1
        while k > 0 and self.s[k] > s:
            k -= 1
        ax, ay = self.points[k]
        bx, by = self.points[k + 1]
        t = (s - self.s[k]) / max(self.s[k + 1] - self.s[k], 1e-9)
        return ax + t * (bx - ax), ay + t * (by - ay)

    def command(self, state: VesselState) -> ThrusterCommand:
        cfg = self.config
        self._project(state.x, state.y)
        end_x, end_y = self.points[-1]
        dist_end = math.hypot(end_x - state.x, end_y - state.y)
        if self.stop_at_end and not self.holding and self.remaining < cfg.arrive_radius \
                and dist_end < cfg.arrive_radius + 1.0:
            self.holding = True
        if self.holding:
            return self._hold(state, end_x, end_y, dist_end)
        tx, ty = self._point_at(self.along + cfg.lookahead)
        if self.remaining < cfg.lookahead:
            tx, ty = end_x, end_y
        psi_d = math.atan2(ty - state.y, tx - state.x)
        err = wrap_angle(psi_d - state.yaw)
        u_d = self.speed * max(0.2, math.cos(err))
        if self.stop_at_end:
            u_d = min(u_d, math.sqrt(2.0 * cfg.decel * max(self.remaining - 0.5, 0.0)) + 0.15)
        u_ref = self._slew(u_d)
        r_d = self.loops.limit_yaw_rate(cfg.heading_gain * err, state.u)
        return self.loops.command(state, u_ref, r_d)

    def _hold(self, state: VesselState, px: float, py: float, dist: float) -> ThrusterCommand:
        cfg = self.config
        c, s = math.cos(state.yaw), math.sin(state.yaw)
        ex = c * (px - state.x) + s * (py - state.y)
        if dist > HOLD_DISTANCE and ex > 0.0:
            psi_d = math.atan2(py - state.y, px - state.x)
        else:
            psi_d = self.final_heading
        err = wrap_angle(psi_d - state.yaw)
        u_d = max(-0.3, min(0.4, cfg.hold_speed_gain * ex))
        if dist < 0.7:
            u_d = 0.0
        u_ref = self._slew(u_d)
        r_d = self.loops.limit_yaw_rate(cfg.heading_gain * err, state.u)
        return self.loops.command(state, u_ref, r_d)

    def _slew(self, u_d: float) -> float:
        cfg = self.config
        u_d = max(-cfg.max_reverse_speed, min(self.speed, u_d))
        up, down = cfg.accel * cfg.dt, 4.0 * cfg.decel * cfg.dt
        self._u_ref = min(self._u_ref + up, max(self._u_ref - down, u_d))
        return self._u_ref
