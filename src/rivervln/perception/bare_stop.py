"""Where a final bare stop ("..., then stop") is expected: a fixed way past the last stage's anchor.

A bare stop names no target, so the phase manager expects it a learned distance past where the stage
before it ended: the plane of the structure just passed (ranged from its waterline at each sighting,
or its fix coming abeam where no sighting ranged it) or the junction of the fork just taken (from
the chart's fork distance). The distance is measured down the channel, in the chart's channel
metres (the third value of :meth:`rivervln.world.chart.ForkChart.locate`) where the observations carry them, else in
metres of travel; after a pass it grows with the lateral offset from the centreline at the plane
(the way back to mid-channel). The constants are fitted on the Train split of dataset seed 0 with the
shipped policy driving, ``python scripts/fit_bare_stop.py --split train --seed 0 --driver pgt-nav``
(after a pass its least-squares line, which is also the sampler's own middle of the window, 32 m +
2.22 x; 60 m after a junction puts all 85 fork routes inside the ±12 m window); the fit uses neither
Val nor Test-Unseen.
"""

from __future__ import annotations

from typing import NamedTuple

from rivervln.perception.ranging import target_range
from rivervln.tasks.oracle import MANEUVER_BEFORE
from rivervln.tasks.plan import Phase

BARE_STOP_AFTER_PASS = 31.8  # m down the channel past the passed structure's plane
BARE_STOP_PER_OFFSET = 2.26  # m more per m of lateral offset from the centreline at the plane
BARE_STOP_AFTER_FORK = 60.0  # m down the channel past the fork's junction
PLANE_RANGE = (2.0, 30.0)  # m: a pass target's waterline range trusted to place its plane ahead


class StopAnchor(NamedTuple):
    """Where the last stage ended: ``odometer`` (m of travel), ``after`` (m past it where the stop is
    expected) and ``channel`` (the chart's channel metres there; None without a chart)."""

    odometer: float
    after: float
    channel: float | None = None


class BareStopAnchor:
    """The anchor of one episode's final bare stop, placed as the stage before it ends."""

    def __init__(self, config):
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.anchor: StopAnchor | None = None
        self._plane: tuple[float, float | None] | None = None  # (odometer, channel) where the plane is expected

    def stop_in(self, odometer: float, channel: float | None) -> float | None:
        """Metres down the channel (of travel, without a chart) left to the expected stop; None unset."""
        a = self.anchor
        if a is None:
            return None
        if a.channel is not None and channel is not None:
            return a.channel + a.after - channel
        return a.after - (odometer - a.odometer)

    def observe(self, manager, fork_before: float | None, distance: float, channel_before: float | None) -> None:
        """After one observation of ``manager`` (a :class:`~rivervln.perception.phase_manager.PhaseManager`):
        ``fork_before`` its fork distance and ``channel_before`` its channel metres at the previous
        observation, ``distance`` m travelled since it."""
        c, plan = self.config, manager.plan
        if plan.phases[-1].phase != Phase.STOP or manager.index < len(plan.phases) - 3 or self.anchor is not None:
            return
        goal = next((p for p in reversed(plan.phases[:-1]) if p.phase in (Phase.PASS, Phase.MANEUVER)), None)
        if goal is None:
            return
        odometer, channel = manager.odometer, manager.channel
        if goal.phase == Phase.MANEUVER:
            ahead = manager.fork_ahead
            if c.bare_stop_after_fork > 0 and fork_before is not None and ahead is not None \
                    and fork_before <= 2.0 * MANEUVER_BEFORE and ahead > fork_before + 5.0:
                junction = None if channel_before is None else channel_before + fork_before
                self.anchor = StopAnchor(odometer - distance + fork_before, c.bare_stop_after_fork, junction)
            return
        if c.bare_stop_after_pass <= 0:
            return
        g = manager.grounding
        if manager.phase != Phase.STOP and g.visible:
            r = target_range(g)
            if PLANE_RANGE[0] <= r <= PLANE_RANGE[1]:
                self._plane = (odometer + r, None if channel is None else channel + r)
        elif self._plane is None and manager.fix is not None and manager.fix.forward <= 0.0:
            f = manager.fix.forward
            self._plane = (odometer + f, None if channel is None else channel + f)
        if self._plane is None:
            return
        if odometer >= self._plane[0] or manager.phase == Phase.STOP:
            offset = abs(manager.offset) if manager.offset is not None else 0.0
            self.anchor = StopAnchor(self._plane[0], c.bare_stop_after_pass + c.bare_stop_per_offset * offset,
                                     self._plane[1])
