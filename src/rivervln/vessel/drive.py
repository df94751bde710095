"""Run a controller on the vessel at its control rate and record the trajectory."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from rivervln.vessel.dynamics import Catamaran, ThrusterCommand, VesselState

STATE_COLUMNS = ("x", "y", "yaw", "u", "v", "r", "n_port", "n_stbd", "t")


class Controller(Protocol):
    """Anything with ``command(state) -> ThrusterCommand`` (e.g. :class:`PathFollower`)."""

    def command(self, state: VesselState) -> ThrusterCommand: ...


@dataclass(frozen=True)
class Trajectory:
    """A recorded run: ``states`` (N, 9) with columns STATE_COLUMNS, sampled at the control rate."""

    states: np.ndarray

    @property
    def t(self) -> np.ndarray:
        return self.states[:, 8]

    @property
    def poses(self) -> np.ndarray:
        return self.states[:, :3]

    @property
    def velocities(self) -> np.ndarray:
        return self.states[:, 3:6]

    @property
    def final(self) -> VesselState:
        return VesselState(*(float(v) for v in self.states[-1]))

    def distance_travelled(self) -> float:
        return float(np.sum(np.hypot(*np.diff(self.states[:, :2], axis=0).T)))


def simulate(vessel: Catamaran, controller: Controller, state: VesselState, duration: float, *,
             rate_hz: float = 20.0, stop: Callable[[VesselState], bool] | None = None) -> Trajectory:
    """Drive ``vessel`` with ``controller`` from ``state`` for up to ``duration`` s at ``rate_hz``.

    ``stop(state)`` ends the run early when it returns True. The first row is the initial state.
    """
    dt = 1.0 / rate_hz
    steps = int(round(duration * rate_hz))
    rows = [_row(state)]
    for _ in range(steps):
        state = vessel.step(state, controller.command(state), dt)
        rows.append(_row(state))
        if stop is not None and stop(state):
            break
    return Trajectory(np.array(rows))


def _row(s: VesselState) -> tuple:
    return (s.x, s.y, s.yaw, s.u, s.v, s.r, s.n_port, s.n_stbd, s.t)
