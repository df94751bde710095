"""The chart's forks: how far the vessel is from the next fork of the river, downstream.

A fork is where a branch of the network ends and its two children begin (the junction). A chart of
the waterway marks it, and a vessel that knows its position on the map (the safety planner's map,
docs/architecture) can read its distance along the channel to the next fork ahead. The query knows
nothing of a route: it finds the branch the vessel is on (the nearest centreline) and answers that
branch's remaining length if the branch forks, else infinity. The chart also gives the channel
coordinate (metres along the centrelines from the network's source, downstream), the point some
metres further down the channel, and the bank point beside a landmark.
World frame, metres; branches run downstream, as the routes do.
"""

from __future__ import annotations

import math

import numpy as np

from rivervln.world.model import World

EDGE_ROOM = 3.0  # m a point down the channel keeps from the banks


class ForkChart:
    """The forks of one ``world`` (built once per world; a query projects onto each branch)."""

    def __init__(self, world: World):
        forking = {b.parent for b in world.branches if b.parent is not None}
        self._branches = [(b, b.id in forking) for b in world.branches]
        # channel metres at each branch's start: the lengths of the branches above it
        self._start = {b.id: sum((world.branch(i).length for i in world.lineage(b.id)[:-1]), 0.0)
                       for b in world.branches}

    def heading_at(self, xy) -> float:
        """The downstream heading (rad, world frame, counter-clockwise from +x) of the channel whose
        centreline is nearest ``xy`` (world x, y m), at the point of it nearest ``xy``."""
        branch, _, s, _ = self._nearest(xy)
        return float(branch.pose_at(s)[2])

    def bank_point(self, xy) -> np.ndarray | None:
        """The bank point beside a landmark at ``xy`` (world x, y m): on the channel whose bank is
        nearest it, the landmark projected onto the centreline and out to the bank on its side; None
        for a point inside a channel (a target in the water). (A route anchors its zone on the nearest
        centreline of its own branches instead; with the true landmark the two differ at a fork's spit
        and on the outside of bends, but with the fixes the vessel actually has (204 closed-loop
        stop-near episodes of seeds 0-2 with a fix) the nearest bank puts the goal within 4 m of the
        anchor in 0.71 of them against 0.66: a box-centre fix errs toward the water, the bank stays near.)"""
        p = np.asarray(xy, float)[:2]
        best_gap, best = math.inf, None
        for branch, _ in self._branches:
            s, d = (float(v) for v in branch.project(p))
            half = float(branch.width_at(s)) / 2
            if abs(d) - half < best_gap:
                best_gap, best = abs(d) - half, branch.point_at(s, math.copysign(half, d))
        return None if best_gap <= 0 else best

    def beside(self, xy, metres: float) -> np.ndarray:
        """The point ``metres`` across the channel from a target in the water at ``xy`` (world x, y m),
        toward the centreline nearest it (past it where the target is nearer it than that): at the
        target's station, so a vessel stopping there lies abreast of the target on its open side (a
        moored boat's channel side, where the expert stops), not in line with it nor between it and
        the bank."""
        branch, _, s, d = self._nearest(xy)
        return np.asarray(branch.point_at(s, d - math.copysign(metres, d)), float)

    def down_channel(self, xy, metres: float, end_margin: float = 12.0) -> np.ndarray:
        """The point ``metres`` further down the channel from ``xy`` (world x, y m; upstream for negative
        ``metres``), at ``xy``'s own lateral offset from the nearest centreline (within the channel's
        half-width there, less ``EDGE_ROOM``): it stays on that branch, ending at its junction where it
        forks, ``end_margin`` m short of the chart's edge where it does not."""
        branch, forks, s, d = self._nearest(xy)
        last = branch.length if forks else max(0.0, branch.length - end_margin)
        s_to = float(np.clip(s + metres, 0.0, max(last, s)))
        room = max(0.0, float(branch.width_at(s_to)) / 2 - EDGE_ROOM)
        return np.asarray(branch.point_at(s_to, float(np.clip(d, -room, room))), float)

    def locate(self, xy) -> tuple[float, float, float]:
        """(:meth:`fork_ahead`, the signed lateral offset m, + left, from the nearest centreline, and the
        channel coordinate there: m along the centrelines from the network's source, downstream) at ``xy``."""
        branch, forks, s, d = self._nearest(xy)
        return (max(0.0, branch.length - s) if forks else math.inf), d, self._start[branch.id] + s

    def _nearest(self, xy):
        """(branch, whether it forks, s m, d m) of the centreline nearest the world point ``xy``."""
        p = np.asarray(xy, float)[:2]
        if not np.all(np.isfinite(p)):
            raise ValueError(f"fork_ahead needs a finite position, got {tuple(p)}")
        best = None
        for branch, forks in self._branches:
            s, d = (float(v) for v in branch.project(p))
            if best is None or abs(d) < abs(best[3]):
                best = (branch, forks, s, d)
        return best

    def fork_ahead(self, xy) -> float:
        """Metres along the channel from ``xy`` (world x, y) to the next fork downstream: the rest of the
        branch whose centreline is nearest, if another branch forks from its end; ``inf`` on a branch
        that ends without a fork. Negative never: past a junction the nearest centreline is a child's."""
        return self.locate(xy)[0]
