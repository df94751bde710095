"""The expert: a geometric reference path for a route, driven by the 20 Hz controller on the vessel.

Path: the route centerline with a smooth lateral offset d(s) (m, + left) that passes every bridge on
the way through an opening's centre (the instructed one, else the widest near the middle), every
gate on the way through its centre, and ends at the terminal's stop point. Offsets change along
smoothstep ramps no steeper than ``MAX_SLOPE``, so the path's curvature stays far inside the vessel's
limits; the path keeps ``MIN_CLEARANCE`` from banks and obstacles. Then the PathFollower drives it on
the catamaran dynamics (≤ 2.0 m/s, ≤ 1.0 rad/s, radius ≥ 2.0 m) with a seeded river current, so the
recorded motion has real inertia. A route whose expert collides, leaves the water or misses its stop
raises :class:`RouteRejected`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from rivervln.errors import RiverVLNError
from rivervln.tasks.features import features_on, neutral_opening, openings_of
from rivervln.tasks.route import Route, RouteGeometry
from rivervln.vessel import Catamaran, ControllerConfig, PathFollower, RiverCurrent, Trajectory, VesselState, simulate
from rivervln.vessel.control import EXPERT_SPEED
from rivervln.world import World
from rivervln.world.footprints import footprint

HOLD = 7.0  # m held at a feature's offset before and after its plane
GATE_POST_PASS = 2.5  # m from a gate post's centre that a line may pass without going through the gate
MAX_SLOPE = 0.6  # lateral metres per metre of travel (~31°)
SMOOTHING = 9.0  # m, width of the moving average over the lateral offset
WAYPOINT_TOLERANCE = 1.0  # m the smoothed path may miss an opening's or gate's centre by
MIN_CLEARANCE = 1.3  # m from the path to banks and obstacles (half-beam 0.54 m + margin)
MAX_EXPERT_CURRENT = 0.3  # m/s, a route's current (the expert's, and the closed loop's) is drawn in [0, this]
GUST_INTERVAL = 8.0  # s, mean time between disturbances (DART-style noise, see Gusts)
GUST_DURATION = (2.0, 4.0)  # s
GUST_ANGLE = (15.0, 35.0)  # degrees the expert's heading is biased by during a gust, at disturbance 1
GUST_FREE_END = 15.0  # m before the stop point without gusts


class RouteRejected(RiverVLNError):
    """The expert cannot execute this route (no clear path, a collision, or a missed stop)."""


@dataclass(frozen=True)
class ExpertRun:
    """The expert's reference path (N, 2), its 20 Hz trajectory, and the current it sailed in."""

    path: np.ndarray
    trajectory: Trajectory
    current_speed: float


def lateral_waypoints(world: World, route: Route) -> list[tuple[float, float]]:
    """(s, d) the expert must pass: every bridge (through an opening) and gate reach (through a gate)
    between start and stop, then the stop point."""
    geo = RouteGeometry(world, route)
    goal_d = {g.attributes.get("bridge_id", g.target_id): g.d for g in route.subgoals if g.kind != "turn"}
    groups: dict[float, list] = {}  # the gates of one reach share their plane
    for f in features_on(world, route.leaf):
        if route.start_s + 3.0 < f.s < route.terminal.s - 1.0:
            groups.setdefault(round(f.s, 3), []).append(f)
    out, previous = [], 0.0
    for plane_s, feats in sorted(groups.items()):
        named = [f for f in feats if f.obj.id in goal_d]
        if named:
            d = goal_d[named[0].obj.id]
        elif feats[0].kind == "bridge":  # any opening will do: the wide one nearest the current line
            openings = [o for o in openings_of(world, feats[0].obj) if o.size[1] >= 6.0] or \
                [neutral_opening(world, feats[0].obj)]
            d = min((o.d for o in openings), key=lambda v: abs(v - previous))
        else:  # gates the instruction does not name: keep the line if it clears every post
            posts = [f.obj.d + p for f in feats for p in f.obj.geometry["posts"]]
            if all(abs(previous - p) > GATE_POST_PASS for p in posts):
                continue
            d = min((f.obj.d for f in feats), key=lambda v: abs(v - previous))
        out.append((plane_s, d))
        previous = d
    _, stop_d = geo.path.project(np.array([route.terminal.point]))
    out.append((route.terminal.s, float(stop_d[0])))
    return out


def lateral_profile(start_s: float, waypoints: list[tuple[float, float]], step: float = 1.0):
    """Along-route samples s (m) from ``start_s`` to the last waypoint and a smooth offset d(s) (m).

    d is held at each waypoint's offset for up to HOLD m either side of it (less where waypoints
    crowd), ramps linearly between holds, and is then smoothed over SMOOTHING m; raises
    RouteRejected if it misses a waypoint by more than WAYPOINT_TOLERANCE or is steeper than MAX_SLOPE.
    """
    end = waypoints[-1][0]
    s = np.arange(start_s, end + 1e-9, step)
    if s[-1] < end:
        s = np.append(s, end)
    ws = np.array([w[0] for w in waypoints])
    if np.any(np.diff(ws) < 0) or ws[0] <= start_s:
        raise RouteRejected("waypoints out of order along the route")
    planes = np.concatenate([[start_s], ws, [end]])
    knots_s, knots_d = [start_s], [0.0]
    for i, (w_s, w_d) in enumerate(waypoints):
        before = min(HOLD, (w_s - planes[i]) / 3)
        after = min(HOLD, (planes[i + 2] - w_s) / 3)
        knots_s += [w_s - before, w_s + after]
        knots_d += [w_d, w_d]
    order = np.argsort(knots_s, kind="stable")
    d = np.interp(s, np.array(knots_s)[order], np.array(knots_d)[order])
    k = int(SMOOTHING / step) | 1
    padded = np.pad(d, k // 2, mode="edge")
    d = np.convolve(padded, np.ones(k) / k, mode="valid")
    d[-1] = waypoints[-1][1]
    miss = np.abs(np.interp(ws, s, d) - np.array([w[1] for w in waypoints]))
    if miss.max() > WAYPOINT_TOLERANCE:
        raise RouteRejected(f"waypoints too close together: the path misses one by {miss.max():.1f} m")
    slope = np.abs(np.diff(d)) / np.maximum(np.diff(s), 1e-9)
    if slope.max() > MAX_SLOPE:
        raise RouteRejected(f"a lateral change of slope {slope.max():.2f} exceeds {MAX_SLOPE}")
    return s, d


DODGE = ("buoy", "barrel", "rock", "dock", "moored_boat")
DODGE_PASS = 3.0  # m kept between the path and the edge of a buoy, barrel, rock, dock or boat


def _dodge_obstacles(world: World, route: Route, path, waypoints, s, d) -> list[tuple[float, float]]:
    """Extra waypoints that steer the path round in-water obstacles it would pass too close to
    (the terminal's own target excepted: the stop point already keeps off it)."""
    extra = []
    for o in world.objects:
        if o.category not in DODGE or o.id == route.terminal.target_id:
            continue
        ring = np.asarray(footprint(o).exterior.coords)
        so, do = path.project(ring)
        if so.max() < s[0] + 5.0 or so.min() > s[-1] - 5.0:
            continue
        lo, hi = float(do.min()), float(do.max())
        window = (s >= so.min() - 2.0) & (s <= so.max() + 2.0)
        if not window.any():
            continue
        here = float(np.mean(d[window]))
        if lo - DODGE_PASS < here < hi + DODGE_PASS:
            target = hi + DODGE_PASS if here >= (lo + hi) / 2 else lo - DODGE_PASS
            extra += [(float(so.min()) - 1.0, target), (float(so.max()) + 1.0, target)]
    return sorted(waypoints[:-1] + extra) + waypoints[-1:]


def expert_path(world: World, route: Route) -> np.ndarray:
    """The reference path (N, 2), world frame, ~1 m spacing; raises RouteRejected if it is not clear."""
    geo = RouteGeometry(world, route)
    waypoints = lateral_waypoints(world, route)
    s, d = lateral_profile(route.start_s, waypoints)
    waypoints = _dodge_obstacles(world, route, geo.path, waypoints, s, d)
    s, d = lateral_profile(route.start_s, waypoints)
    pts = geo.path.point_at(s, d)
    pts[-1] = route.terminal.point
    clear = world.clearance(pts)
    if clear.min() < MIN_CLEARANCE:
        i = int(np.argmin(clear))
        raise RouteRejected(f"the reference path passes {clear[i]:.2f} m from an obstacle or bank at s={s[i]:.0f} m")
    return pts


class Gusts:
    """DART-style noise on the expert's actions (Laskey et al., "DART: Noise Injection for Robust
    Imitation Learning", CoRL 2017): at random times, for a few seconds, the expert steers as if its
    heading were off by a random angle, so the vessel swings off the reference; the path follower's
    recovery becomes part of the demonstration, and a policy learns to correct the deviations its own
    errors cause in closed loop. Seeded by ``rng``; none in the last ``GUST_FREE_END`` m before the stop."""

    def __init__(self, follower: PathFollower, rng: np.random.Generator, scale: float, rate_hz: float = 20.0):
        self.follower, self.rng, self.scale = follower, rng, float(scale)
        self.dt = 1.0 / rate_hz
        self.ticks, self.bias = 0, 0.0

    def command(self, state: VesselState):
        if self.ticks == 0 and self.follower.remaining > GUST_FREE_END \
                and self.rng.random() < self.dt / GUST_INTERVAL:
            self.ticks = int(self.rng.uniform(*GUST_DURATION) / self.dt)
            self.bias = self.rng.choice([-1.0, 1.0]) * math.radians(self.rng.uniform(*GUST_ANGLE)) * self.scale
        if self.ticks > 0:
            self.ticks -= 1
            return self.follower.command(dataclasses.replace(state, yaw=state.yaw + self.bias))
        return self.follower.command(state)


def drive_expert(world: World, route: Route, rng: np.random.Generator, disturbance: float = 0.0) -> ExpertRun:
    """Drive the route's reference path with the 20 Hz controller; raise RouteRejected on any failure.
    ``disturbance`` > 0 adds :class:`Gusts` of that strength (the training split's demonstrations)."""
    path = expert_path(world, route)
    current_speed = float(rng.uniform(0.0, MAX_EXPERT_CURRENT))
    vessel = Catamaran(current=RiverCurrent(world, max_speed=current_speed))
    follower = PathFollower(vessel, path, ControllerConfig(max_speed=EXPERT_SPEED))
    controller = Gusts(follower, rng, disturbance) if disturbance > 0 else follower
    geo = RouteGeometry(world, route)
    start = geo.start_pose()
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    traj = simulate(vessel, controller, VesselState.from_pose(start), 3.0 * length / 1.0 + 30.0, stop=follower.arrived)
    if world.footprint_collides(traj.poses[::2]).any():
        raise RouteRejected("the expert's hull touched a bank or an obstacle")
    final = traj.final
    if not geo.terminal_satisfied(final.x, final.y, final.speed):
        off = math.dist((final.x, final.y), route.terminal.point)
        raise RouteRejected(f"the expert missed the stop ({off:.1f} m from the stop point at {final.speed:.2f} m/s)")
    return ExpertRun(path, traj, current_speed)
