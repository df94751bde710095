"""The safety shield: each decision's motion is simulated before the vessel executes it.

The safety planner keeps the *path* out of the inflated obstacles, but the hull does not ride on its
path: in a turn the line-of-sight follower cuts the corner, the stern swings out, and the current sets
the boat sideways while it is slow (the catamaran has no lateral thrust). So before a path goes to the
follower, the shield simulates the vessel on it (the same dynamics and controllers, in the current the
vessel measures where it is, taken as uniform) for one decision interval and then a stop and hold
where that leaves it, ``horizon`` seconds more, and tests the hull's footprint, grown by
``hull_margin`` on every side, against the map's banks and obstacles. A motion is accepted only when
the vessel can still come to rest safely after it (the "backup" test of model-predictive safety
filters). Candidates, in order; the first that passes is executed:

1. ``as planned``: the executor's path at cruise speed;
2. ``slow``: the same path at ``slow_speed`` (tighter turns, a shorter stop);
3. ``crawl``: the same path at ``crawl_speed`` (the hull turns nearly in place);
4. ``back off``: hold a point ``back_off`` m astern (the follower backs up to it on its heading), which
   makes room for the next decision's try (a vessel that only stops there sees the same view again);
5. ``halt``: stop and hold here.

If none passes, the one whose first contact comes latest is executed. Far from everything (more
clearance than the vessel can cover in the simulated time) nothing is simulated.
World frame, REP-103; m, s, m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rivervln.config import check_ranges, from_dict
from rivervln.planning.executor import hold_path
from rivervln.vessel import Catamaran, PathFollower, UniformCurrent, VesselState
from rivervln.world import World
from rivervln.world.queries import HULL_BEAM, HULL_LENGTH, FootprintWatch

CANDIDATES = ("as planned", "slow", "crawl", "back off", "halt")
REACH_DECEL = 0.3  # m/s^2 assumed in the reach bound: below the closed loop's STOP_DECEL, so the bound errs long
ON_PLAN = CANDIDATES[:3]  # the executor's own path, at some speed: its stop stays the agent's stop


# A zero brake bounds the reach at infinity; a horizon of 1e9 s simulates forever.
SHIELD_BOUNDS = {"horizon": (0.1, 60.0), "hull_margin": (0.0, 5.0), "slow_speed": (0.01, 10.0),
                 "crawl_speed": (0.01, 10.0), "back_off": (0.0, 50.0), "brake": (0.01, 10.0)}


@dataclass(frozen=True)
class ShieldConfig:
    horizon: float = 4.0  # s of stopping and holding simulated after the decision's interval
    hull_margin: float = 0.05  # m added to every side of the hull in the simulated test
    slow_speed: float = 0.6  # m/s, the speed cap of the "slow" candidate
    crawl_speed: float = 0.25  # m/s, the speed cap of the "crawl" candidate
    back_off: float = 2.0  # m astern that the "back off" candidate holds
    brake: float = REACH_DECEL  # m/s², the deceleration assumed when bounding how far the vessel can get

    def __post_init__(self) -> None:
        check_ranges(self, SHIELD_BOUNDS, where="shield config")

    @classmethod
    def from_dict(cls, data: dict) -> ShieldConfig:
        return from_dict(cls, data, where="shield config")


@dataclass(frozen=True)
class Guarded:
    """What the follower is given: ``path`` (N, 2) world frame, ``stop`` whether to come to rest at its
    end, ``speed`` m/s cap (None: cruise); ``choice`` the candidate taken (one of :data:`CANDIDATES`);
    ``contact_in`` s to the first simulated contact of the planned motion (None: none, or not
    simulated); ``record`` what the episode record keeps (None when the plan passed untouched)."""

    path: np.ndarray
    stop: bool
    speed: float | None
    choice: str
    contact_in: float | None
    record: dict | None

    @property
    def on_plan(self) -> bool:
        """Whether the executor's path is kept (at some speed), so a terminal stop stays terminal."""
        return self.choice in ON_PLAN


class Shield:
    """One world's shield (its footprint test is built once)."""

    def __init__(self, world: World, config: ShieldConfig | None = None):
        self.config = c = config or ShieldConfig()
        self.map = world.map
        self.watch = FootprintWatch(world.map, HULL_LENGTH + 2 * c.hull_margin, HULL_BEAM + 2 * c.hull_margin)

    def guard(self, follower: PathFollower, vessel: Catamaran, state: VesselState, path: np.ndarray,
              stop: bool, interval: float) -> Guarded:
        """The motion to execute for the next ``interval`` s, given the executor's ``path`` and ``stop``;
        ``follower`` is the session's (left untouched), ``vessel`` its model."""
        c = self.config
        path = np.asarray(path, float)
        current = vessel.current.velocity(state.x, state.y)
        reach = self._reach(follower.cruise, math.hypot(*current), interval)
        if float(self.map.clearance(np.array([[state.x, state.y]]))[0]) - self.watch.radius > reach:
            return Guarded(path, stop, None, CANDIDATES[0], None, None)
        model = Catamaran(vessel.params, UniformCurrent(*current), internal_rate_hz=1.0 / vessel.internal_dt)
        here = np.array([state.x, state.y])
        astern = here - c.back_off * np.array([math.cos(state.yaw), math.sin(state.yaw)])
        options = [(path, stop, None), (path, stop, c.slow_speed), (path, stop, c.crawl_speed),
                   (hold_path(astern, state.yaw), True, None), (hold_path(here, state.yaw), True, None)]
        usable = [True, follower.cruise > c.slow_speed, follower.cruise > c.crawl_speed, True, True]
        contacts: list[float] = []
        for name, (p, s, v), use in zip(CANDIDATES, options, usable, strict=True):
            if not use:
                contacts.append(-1.0)  # not tried, never taken
                continue
            t = self._contact(follower, model, state, p, s, v, interval)
            if t is None:
                rec = None if name == CANDIDATES[0] else {"choice": name, "contacts": _rounded(contacts)}
                return Guarded(p, s, v, name, contacts[0] if contacts else None, rec)
            contacts.append(t)
        k = int(np.argmax(contacts))
        p, s, v = options[k]
        return Guarded(p, s, v, CANDIDATES[k], contacts[0],
                       {"choice": CANDIDATES[k], "contacts": _rounded(contacts), "unavoidable": True})

    def _reach(self, speed: float, current: float, interval: float) -> float:
        """m the hull's centre can get from here in the simulated time: at ``speed`` for the interval,
        then its stopping distance, plus the current's set over the whole time."""
        c = self.config
        return speed * interval + speed ** 2 / (2 * c.brake) + current * (interval + c.horizon) + 1.0

    def _contact(self, follower: PathFollower, model: Catamaran, state: VesselState, path: np.ndarray,
                 stop: bool, speed: float | None, interval: float) -> float | None:
        """s to the first contact of the simulated hull (None: none) on ``path`` for ``interval`` s,
        then stopping and holding ``horizon`` s where that left it."""
        twin = follower.copy()
        twin.retarget(path, stop_at_end=stop, speed=speed)
        s, t = state, 0.0
        for seconds in (interval, self.config.horizon):
            for _ in range(int(round(seconds / twin.config.dt))):
                s = model.step(s, twin.command(s), twin.config.dt)
                t += twin.config.dt
                if self.watch.collides(s.pose):
                    return t
            twin.retarget(hold_path((s.x, s.y), s.yaw), stop_at_end=True)  # then stop and hold where it got
        return None


def _rounded(contacts: list[float]) -> list[float | None]:
    """The record's contact times (s; None: a candidate not tried)."""
    return [None if t < 0 else round(t, 2) for t in contacts]

