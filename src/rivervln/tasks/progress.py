"""The evaluator's view of a route's instruction-critical stages, from the vessel's track alone.

A pass stage is **done** when the track crosses the stage's plane (along-route s of the bridge or
gate) inside the right opening (pass_opening), inside any opening (pass_bridge), or between the gate's
posts (pass_gate); crossing inside another opening, or outside the gate, is a **wrong passage**. A turn
is done once the vessel is ``TURN_DEPTH`` m down the instructed branch and outside its siblings' channels
(the children's corridors overlap near the junction); down a sibling branch it is a wrong passage (the
instruction-inconsistent direction); the last such decision stands. Positions are world frame (m); the lateral
offset d is + left of the route's centerline, as :meth:`rivervln.world.Branch.project`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rivervln.tasks.route import Route, RouteGeometry, branch_offsets
from rivervln.world import World

TURN_DEPTH = 15.0  # m along a fork's child branch at which the branch taken is decided


@dataclass
class StageState:
    kind: str
    status: str = "pending"  # pending | done | wrong
    detail: str = ""
    wrong_entered: bool = False  # a turn's track went down a wrong branch at some point (WPR counts it)


class StageTracker:
    """Feed it the vessel's positions in order; it marks each pass stage done or wrong once, and each
    turn by the branch the track is last decided in (remembering whether it ever entered a wrong one)."""

    def __init__(self, world: World, route: Route):
        self.world, self.route = world, route
        self.geo = RouteGeometry(world, route)
        self.stages = [StageState(g.kind) for g in route.subgoals]
        self._prev: tuple[float, float] | None = None
        offsets = branch_offsets(world, route.leaf)
        self._forks = {}
        for i, g in enumerate(route.subgoals):
            if g.kind == "turn":
                child = min(offsets, key=lambda b: abs(offsets[b] - g.s))
                parent = world.branch(child).parent
                siblings = [b.id for b in world.branches if b.parent == parent and b.id != child]
                self._forks[i] = (child, siblings, _channel_box([world.branch(b) for b in [child, *siblings]]))

    @property
    def completed(self) -> int:
        return sum(st.status == "done" for st in self.stages)

    @property
    def wrong_passage(self) -> bool:
        return any(st.status == "wrong" or st.wrong_entered for st in self.stages)

    @property
    def all_done(self) -> bool:
        return all(st.status == "done" for st in self.stages)

    def update(self, xy) -> None:
        xy = np.asarray(xy, float)
        s_arr, d_arr = self.geo.path.project(xy.reshape(1, 2))
        s, d = float(s_arr[0]), float(d_arr[0])
        for i, (g, st) in enumerate(zip(self.route.subgoals, self.stages, strict=True)):
            if g.kind == "turn":
                self._turn(i, xy)
            elif st.status != "pending":
                continue
            elif self._prev is not None and self._prev[0] < g.s <= s:
                t = (g.s - self._prev[0]) / max(s - self._prev[0], 1e-9)
                self._crossing(i, self._prev[1] + t * (d - self._prev[1]))
        self._prev = (s, d)

    def _crossing(self, i: int, d: float) -> None:
        g, st = self.route.subgoals[i], self.stages[i]
        target = self.world.object(g.target_id)
        if g.kind == "pass_gate":
            inside = abs(d - target.d) <= target.size[1] / 2
            st.status, st.detail = ("done", "between the posts") if inside else ("wrong", "outside the gate")
            return
        bridge = target if g.kind == "pass_bridge" else self.world.object(target.parent)
        openings = [o for o in self.world.children(bridge.id) if o.category == "bridge_opening"]
        hit = next((o for o in openings if abs(d - o.d) <= o.size[1] / 2), None)
        if hit is None:
            return  # through a pier or abutment: a collision, scored as such
        if g.kind == "pass_bridge" or hit.id == target.id:
            st.status, st.detail = "done", f"opening {hit.attributes.get('side')}"
        else:
            st.status, st.detail = "wrong", f"opening {hit.attributes.get('side')} instead of " \
                                            f"{target.attributes.get('side')}"

    def _turn(self, i: int, xy: np.ndarray) -> None:
        """The branch is decided where the track is ``TURN_DEPTH`` m down one child and outside every
        sibling's channel (past the overlap of the children's corridors at the junction); a later such
        sample down another child re-decides it, so the status says where the track ended up."""
        child, siblings, box = self._forks[i]
        if not (box[0] <= xy[0] <= box[2] and box[1] <= xy[1] <= box[3]):
            return  # outside every one of the fork's channels: nothing to decide
        family = [child, *siblings]
        inside = {b: _in_channel(self.world.branch(b), xy) for b in family}
        for bid in family:
            depth, within = inside[bid]
            if within and depth >= TURN_DEPTH and not any(inside[o][1] for o in family if o != bid):
                st = self.stages[i]
                st.status = "done" if bid == child else "wrong"
                st.wrong_entered = st.wrong_entered or bid != child
                st.detail = f"branch {bid} ({self.world.branch(bid).side})"
                return


def _in_channel(branch, xy: np.ndarray) -> tuple[float, bool]:
    """(along-branch s in m, whether ``xy`` lies inside the branch's channel width there)."""
    s, d = branch.project(xy.reshape(1, 2))
    s0, d0 = float(s[0]), float(d[0])
    return s0, 0.0 < s0 < branch.length and abs(d0) <= float(branch.width_at(s0)) / 2


def _channel_box(branches) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) holding every point inside any of ``branches``' channels: a point within
    half a width of its nearest centerline point lies within the widest half-width of the points' box."""
    pts = np.concatenate([b.points for b in branches])
    pad = max(float(b.widths.max()) for b in branches) / 2
    (x0, y0), (x1, y1) = pts.min(0) - pad, pts.max(0) + pad
    return float(x0), float(y0), float(x1), float(y1)
