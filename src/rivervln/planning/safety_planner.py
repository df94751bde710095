"""The safety planner: the policy gives intent, the planner keeps the hull off piers and banks.

On the known map (world frame, m): the occupancy grid is inflated by the vessel's half-beam plus a
margin; an 8-connected A* runs from the current position to the W3 anchor with a step cost that grows
with the distance from the predicted six-waypoint corridor, so the path follows the policy's intent
wherever that is free. If W3 lies in an obstacle, the goal is the free point nearest to W3 within a
band of 3 m around the corridor.
The grid path is shortened by line-of-sight checks before it goes to the path follower.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from rivervln.config import check_ranges, from_dict
from rivervln.vessel import OtterParams
from rivervln.world import World

SQRT2 = math.sqrt(2.0)


# A cell of 0 m or a window of 1e9 m would make a grid that never ends; a negative margin plans into the banks.
PLANNER_BOUNDS = {"resolution": (0.05, 5.0), "margin": (0.0, 10.0), "corridor_weight": (0.0, 100.0),
                  "corridor_cap": (0.0, 100.0), "corridor_band": (0.0, 50.0), "stop_clearance": (0.0, 10.0),
                  "window": (1.0, 200.0), "max_expansions": (1, 10_000_000)}


@dataclass(frozen=True)
class PlannerConfig:
    resolution: float = 0.5  # m per grid cell
    margin: float = 0.8  # m of inflation beyond the half-beam (the bow is 1 m ahead of the path)
    corridor_weight: float = 1.5  # extra cost per metre of a step, per metre away from the corridor
    corridor_cap: float = 4.0  # m beyond which the corridor penalty stops growing
    corridor_band: float = 3.0  # m from the corridor a blocked W3 may be moved to
    stop_clearance: float = 0.8  # m beyond the inflation a point where the vessel stops must keep (its bow)
    window: float = 14.0  # m of search box around the start and goal
    max_expansions: int = 20_000

    def __post_init__(self) -> None:
        check_ranges(self, PLANNER_BOUNDS, integers=("max_expansions",), where="planner config")

    @classmethod
    def from_dict(cls, data: dict) -> PlannerConfig:
        return from_dict(cls, data, where="planner config")


@dataclass(frozen=True)
class PlannedPath:
    """``points`` (N, 2) world frame from the start position to the goal; ``goal_moved`` when W3 was
    blocked and the nearest free corridor point was used; ``found`` False when no free path exists."""

    points: np.ndarray
    goal_moved: bool
    found: bool


class SafetyPlanner:
    """A* on one world's inflated occupancy grid; built once per world (about 0.1 s)."""

    def __init__(self, world: World, config: PlannerConfig | None = None, half_beam: float | None = None):
        self.config = c = config or PlannerConfig()
        self.half_beam = OtterParams().beam / 2.0 if half_beam is None else float(half_beam)
        self.inflation = self.half_beam + c.margin
        self.grid = world.occupancy_grid(c.resolution, inflate=self.inflation)
        self.blocked = self.grid.occupied
        self.room = self.grid.distance_field()  # m from each free cell to the inflated obstacles

    def can_stop_at(self, points) -> np.ndarray:
        """Whether the vessel may come to rest at world points: free, with ``stop_clearance`` to spare."""
        rc = self.grid.world_to_cell(np.asarray(points, float))
        rows, cols = self.room.shape
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < rows) & (rc[..., 1] >= 0) & (rc[..., 1] < cols)
        out = np.zeros(rc.shape[:-1], bool)
        out[inside] = self.room[rc[..., 0][inside], rc[..., 1][inside]] >= self.config.stop_clearance
        return out

    def stop_short(self, path: np.ndarray) -> np.ndarray:
        """``path`` cut back to its last point where the vessel may come to rest (its start if none)."""
        dense = _densify(np.asarray(path, float), self.config.resolution * 0.5)
        ok = np.flatnonzero(self.can_stop_at(dense))
        end = dense[ok[-1]] if len(ok) else dense[0]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
        keep = s[ok[-1]] if len(ok) else 0.0
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
        return np.vstack([np.asarray(path)[arc < keep - 1e-6], end[None]])

    def is_free(self, points) -> np.ndarray:
        return ~self.grid.is_occupied(points)

    def segment_free(self, a, b) -> bool:
        n = max(2, int(math.ceil(math.dist(a, b) / (self.config.resolution * 0.5))) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        return bool(self.is_free(np.asarray(a) * (1 - t) + np.asarray(b) * t).all())

    def plan(self, start_xy, corridor_world) -> PlannedPath:
        """A free path from ``start_xy`` to the W3 anchor ``corridor_world[2]``.

        ``corridor_world`` (K >= 3, 2): the predicted waypoints W1..WK in the world frame."""
        start = np.asarray(start_xy, float)
        corridor = np.vstack([start[None], np.asarray(corridor_world, float)[:, :2]])
        goal, moved = self._goal(corridor)
        if goal is None:
            return PlannedPath(start[None].repeat(2, 0), True, False)
        if self.segment_free(start, goal) and self._near_corridor(start, goal, corridor):
            return PlannedPath(np.stack([start, goal]), moved, True)
        cells = self._astar(start, goal, corridor)
        if cells is None:
            return PlannedPath(start[None].repeat(2, 0), moved, False)
        pts = self.grid.cell_to_world(np.array(cells))
        pts[0], pts[-1] = start, goal
        return PlannedPath(self._shortcut(pts), moved, True)

    def _goal(self, corridor: np.ndarray) -> tuple[np.ndarray | None, bool]:
        """W3 if it is free, else the free point nearest W3 within ``corridor_band`` of the corridor
        (so a prediction that clips a pier slides into the opening beside it)."""
        w3 = corridor[3]
        if self.is_free(w3[None])[0]:
            return w3, False
        c = self.config
        r = c.corridor_band + self.inflation + c.stop_clearance + 2.0
        (r0, c0), (r1, c1) = self.grid.world_to_cell(w3 - r), self.grid.world_to_cell(w3 + r)
        rows, cols = self.blocked.shape
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, rows - 1), min(c1, cols - 1)
        if r1 < r0 or c1 < c0:
            return None, True
        rr, cc = np.mgrid[r0:r1 + 1, c0:c1 + 1]
        free = ~self.blocked[rr, cc]
        pts = self.grid.cell_to_world(np.stack([rr[free], cc[free]], -1))
        if not len(pts):
            return None, True
        pts = pts[(_distance_to_polyline(pts, corridor) <= c.corridor_band) & self.can_stop_at(pts)]
        if not len(pts):
            return None, True
        return pts[np.argmin(np.linalg.norm(pts - w3, axis=1))], True

    def _near_corridor(self, a, b, corridor: np.ndarray) -> bool:
        mid = (np.asarray(a) + np.asarray(b)) / 2
        return _distance_to_polyline(mid[None], corridor)[0] < 1.0

    def _astar(self, start: np.ndarray, goal: np.ndarray, corridor: np.ndarray) -> list | None:
        c = self.config
        lo = np.minimum(start, goal) - c.window
        hi = np.maximum(start, goal) + c.window
        (r0, c0), (r1, c1) = self.grid.world_to_cell(lo), self.grid.world_to_cell(hi)
        rows, cols = self.blocked.shape
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, rows - 1), min(c1, cols - 1)
        blocked = self.blocked[r0:r1 + 1, c0:c1 + 1].copy()
        sr, sc = self.grid.world_to_cell(start) - (r0, c0)
        gr, gc = self.grid.world_to_cell(goal) - (r0, c0)
        h, w = blocked.shape
        if not (0 <= sr < h and 0 <= sc < w and 0 <= gr < h and 0 <= gc < w):
            return None
        if blocked[sr, sc]:  # inside the inflation: let the search leave it
            blocked &= ~_component(blocked, sr, sc)
        rr, cc = np.mgrid[r0:r1 + 1, c0:c1 + 1]
        centres = self.grid.cell_to_world(np.stack([rr, cc], -1)).reshape(-1, 2)
        away = np.minimum(_distance_to_polyline(centres, corridor), c.corridor_cap).reshape(h, w)
        penalty = (1.0 + c.corridor_weight * away) * c.resolution
        found = _astar_grid(blocked, penalty, (int(sr), int(sc)), (int(gr), int(gc)), c.max_expansions,
                            c.resolution)
        return None if found is None else [(r + r0, q + c0) for r, q in found]

    def _shortcut(self, pts: np.ndarray) -> np.ndarray:
        out = [pts[0]]
        i = 0
        while i < len(pts) - 1:
            j = len(pts) - 1
            while j > i + 1 and not self.segment_free(pts[i], pts[j]):
                j -= 1
            out.append(pts[j])
            i = j
        return np.array(out)


def _astar_grid(blocked: np.ndarray, penalty: np.ndarray, start, goal, max_expansions: int, res: float):
    h, w = blocked.shape
    g = {start: 0.0}
    parent = {start: None}
    gr, gc = goal
    heap = [(0.0, start)]
    moves = [(-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0),
             (-1, -1, SQRT2), (-1, 1, SQRT2), (1, -1, SQRT2), (1, 1, SQRT2)]
    closed = set()
    while heap and len(closed) < max_expansions:
        _, node = heapq.heappop(heap)
        if node in closed:
            continue
        if node == goal:
            path = []
            while node is not None:
                path.append(node)
                node = parent[node]
            return path[::-1]
        closed.add(node)
        r, q = node
        for dr, dq, step in moves:
            nr, nq = r + dr, q + dq
            if not (0 <= nr < h and 0 <= nq < w) or blocked[nr, nq]:
                continue
            if dr and dq and (blocked[r, nq] or blocked[nr, q]):
                continue  # no corner cutting past an obstacle
            cost = g[node] + step * 0.5 * (penalty[r, q] + penalty[nr, nq])
            nxt = (nr, nq)
            if cost < g.get(nxt, math.inf):
                g[nxt] = cost
                parent[nxt] = node
                heapq.heappush(heap, (cost + math.hypot(nr - gr, nq - gc) * res, nxt))
    return None


def _component(blocked: np.ndarray, r: int, c: int) -> np.ndarray:
    labels, _ = ndimage.label(blocked)
    return labels == labels[r, c]


def _densify(polyline: np.ndarray, step: float) -> np.ndarray:
    out = [polyline[:1]]
    for a, b in zip(polyline[:-1], polyline[1:], strict=True):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / step)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a * (1 - t) + b * t)
    return np.concatenate(out)


def _distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    len2 = np.maximum(np.sum(ab * ab, 1), 1e-12)
    p = points[:, None, :]
    t = np.clip(np.sum((p - a) * ab, -1) / len2, 0.0, 1.0)
    d = np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)
    return d.min(1)
