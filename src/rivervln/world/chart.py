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

    def fork_ahead(self, xy) -> float:
        """Metres along the channel from ``xy`` (world x, y) to the next fork downstream: the rest of the
        branch whose centreline is nearest, if another branch forks from its end; ``inf`` on a branch
        that ends without a fork. Negative never: past a junction the nearest centreline is a child's."""
        p = np.asarray(xy, float)[:2]
        if not np.all(np.isfinite(p)):
            raise ValueError(f"fork_ahead needs a finite position, got {tuple(p)}")
        best, ahead = math.inf, math.inf
        for branch, forks in self._branches:
            s, d = branch.project(p)
            off = abs(float(d))
            if off < best:
                best, ahead = off, (max(0.0, branch.length - float(s)) if forks else math.inf)
        return ahead
