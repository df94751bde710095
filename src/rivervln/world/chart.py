"""The chart's forks: how far the vessel is from the next fork of the river, downstream.

A fork is where a branch of the network ends and its two children begin (the junction). A chart of
the waterway marks it, and a vessel that knows its position on the map (the safety planner's map,
docs/architecture) can read its distance along the channel to the next fork ahead. The query knows
nothing of a route: it finds the branch the vessel is on (the nearest centreline) and answers that
branch's remaining length if the branch forks, else infinity. World frame, metres; branches run
downstream, as the routes do.
"""

from __future__ import annotations

import math

import numpy as np

from rivervln.world.model import World


class ForkChart:
    """The forks of one ``world`` (built once per world; a query projects onto each branch)."""

    def __init__(self, world: World):
        forking = {b.parent for b in world.branches if b.parent is not None}
        self._branches = [(b, b.id in forking) for b in world.branches]

    def heading_at(self, xy) -> float:
        """The downstream heading (rad, world frame, counter-clockwise from +x) of the channel whose
        centreline is nearest ``xy`` (world x, y m), at the point of it nearest ``xy``."""
        branch, _, s, _ = self._nearest(xy)
        return float(branch.pose_at(s)[2])

    def bank_point(self, xy) -> np.ndarray | None:
        """The bank point beside a landmark at ``xy`` (world x, y m): on the channel whose bank is
        nearest it, the landmark projected onto the centreline and out to the bank on its side; None
        for a point inside a channel (a target in the water)."""
        p = np.asarray(xy, float)[:2]
        best_gap, best = math.inf, None
        for branch, _ in self._branches:
            s, d = (float(v) for v in branch.project(p))
            half = float(branch.width_at(s)) / 2
            if abs(d) - half < best_gap:
                best_gap, best = abs(d) - half, branch.point_at(s, math.copysign(half, d))
        return None if best_gap <= 0 else best

    def locate(self, xy) -> tuple[float, float]:
        """(:meth:`fork_ahead`, the signed lateral offset m, + left, from the nearest centreline) at ``xy``."""
        branch, forks, s, d = self._nearest(xy)
        return (max(0.0, branch.length - s) if forks else math.inf), d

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
