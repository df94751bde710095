"""Fast spatial queries on a world: navigable water, clearance, occupancy grids, footprint collision.

All coordinates are world frame (m). Queries are vectorised over point or pose arrays and use
shapely's prepared geometries and an STRtree over the obstacle parts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import shapely
from scipy import ndimage

from rivervln.geometry import body_to_world_points
from rivervln.world.footprints import obstacle_parts
from rivervln.world.objects import WorldObject

# The hull's footprint (m), the one home of these numbers: the Otter USV's length and beam (Fossen's MSS
# toolbox), read by the collision queries here and by vessel.params.OtterParams.
HULL_LENGTH = 2.0
HULL_BEAM = 1.08


@dataclass(frozen=True)
class OccupancyGrid:
    """A boolean grid over the world, True = blocked (land or obstacle).

    Cell (row i, column j) covers x in [x0 + j*res, x0 + (j+1)*res), y in [y0 + i*res, ...).
    """

    origin: tuple[float, float]
    resolution: float
    occupied: np.ndarray  # (rows, cols) bool

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    def world_to_cell(self, points) -> np.ndarray:
        """Integer (row, col) of world points ``(..., 2)`` (may lie outside the grid)."""
        pts = np.asarray(points, float)
        col = np.floor((pts[..., 0] - self.origin[0]) / self.resolution).astype(int)
        row = np.floor((pts[..., 1] - self.origin[1]) / self.resolution).astype(int)
        return np.stack([row, col], -1)

    def cell_to_world(self, cells) -> np.ndarray:
        """World (x, y) of cell centres for integer ``(..., 2)`` (row, col)."""
        c = np.asarray(cells, float)
        return np.stack([self.origin[0] + (c[..., 1] + 0.5) * self.resolution,
                         self.origin[1] + (c[..., 0] + 0.5) * self.resolution], -1)

    def is_occupied(self, points) -> np.ndarray:
        """True where a world point is blocked; points outside the grid count as blocked."""
        rc = self.world_to_cell(points)
        rows, cols = self.occupied.shape
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < rows) & (rc[..., 1] >= 0) & (rc[..., 1] < cols)
        out = np.ones(rc.shape[:-1], bool)
        out[inside] = self.occupied[rc[..., 0][inside], rc[..., 1][inside]]
        return out

    def distance_field(self) -> np.ndarray:
        """Distance (m) from each free cell centre to the nearest blocked cell (0 on blocked cells)."""
        return ndimage.distance_transform_edt(~self.occupied) * self.resolution


class MappedWorld(Protocol):
    """What a :class:`WaterMap` reads of a world (a ``world.model.World``, which imports this module)."""

    @property
    def water(self) -> shapely.Geometry: ...

    @property
    def objects(self) -> Sequence[WorldObject]: ...

    @property
    def bounds(self) -> tuple[float, float, float, float]: ...


class WaterMap:
    """Prepared geometry of one world for repeated queries."""

    def __init__(self, world: MappedWorld):
        self.world = world
        self.water = world.water
        parts = [p for o in world.objects for p in obstacle_parts(o)]
        self.obstacles: list[shapely.Polygon] = parts
        self.obstacle_union = shapely.union_all(parts) if parts else shapely.Polygon()
        self.tree = shapely.STRtree(parts) if parts else None
        self.free = self.water.difference(self.obstacle_union) if parts else self.water
        self.blocked_boundary = shapely.union_all([self.water.boundary, self.obstacle_union.boundary]) \
            if parts else self.water.boundary
        for g in (self.water, self.free, self.blocked_boundary):
            shapely.prepare(g)

    def in_water(self, points) -> np.ndarray:
        pts = np.asarray(points, float)
        return shapely.contains_xy(self.free, pts[..., 0], pts[..., 1])

    def clearance(self, points) -> np.ndarray:
        pts = np.asarray(points, float)
        flat = pts.reshape(-1, 2)
        dist = shapely.distance(shapely.points(flat), self.blocked_boundary)
        dist = np.where(self.in_water(flat), dist, 0.0)
        return dist.reshape(pts.shape[:-1])

    def occupancy_grid(self, resolution: float = 0.5, inflate: float = 0.0) -> OccupancyGrid:
        if resolution <= 0:
            raise ValueError(f"resolution must be positive (m); got {resolution}")
        xmin, ymin, xmax, ymax = self.world.bounds
        cols = int(np.ceil((xmax - xmin) / resolution))
        rows = int(np.ceil((ymax - ymin) / resolution))
        xs = xmin + (np.arange(cols) + 0.5) * resolution
        ys = ymin + (np.arange(rows) + 0.5) * resolution
        gx, gy = np.meshgrid(xs, ys)
        occupied = ~shapely.contains_xy(self.free, gx, gy)
        if inflate > 0:
            free_dist = ndimage.distance_transform_edt(~occupied) * resolution
            occupied = free_dist <= inflate
            if self.obstacles:  # exact for obstacles: a post thinner than a cell can miss every cell centre
                occupied |= shapely.contains_xy(self.obstacle_union.buffer(inflate), gx, gy)
        return OccupancyGrid((xmin, ymin), resolution, occupied)

    def footprint_collides(self, poses_world, length: float = HULL_LENGTH, beam: float = HULL_BEAM) -> np.ndarray:
        poses = np.asarray(poses_world, float)
        flat = poses.reshape(-1, 3)
        hl, hw = length / 2.0, beam / 2.0
        local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
        rects = shapely.polygons(body_to_world_points(flat[:, None, :], local[None, :, :]))
        hit = ~shapely.contains(self.water, rects)
        if self.tree is not None:
            idx = self.tree.query(rects, predicate="intersects")
            if idx.size:
                hit[np.unique(idx[0])] = True
        return hit.reshape(poses.shape[:-1])


class FootprintWatch:
    """``collides(pose)`` for one hull moving continuously through a world: the answers of
    :meth:`WaterMap.footprint_collides`, with far fewer geometry queries.

    Where the hull's centre has clearance ``d`` (free water all round, up to the nearest bank or
    obstacle) and the hull fits in a circle of radius ``R`` about it (half its diagonal), no pose whose
    centre lies within ``d - R`` of that point can touch anything, whatever its heading. So after one
    clearance query the next poses inside that disc need no query at all; only near a bank does every
    pose get the exact footprint test."""

    def __init__(self, water_map: WaterMap, length: float = HULL_LENGTH, beam: float = HULL_BEAM):
        self.map, self.length, self.beam = water_map, length, beam
        self.radius = math.hypot(length / 2.0, beam / 2.0)
        self._centre = (0.0, 0.0)
        self._safe = -1.0  # m around _centre where no pose collides; negative: nothing known

    def collides(self, pose) -> bool:
        x, y = float(pose[0]), float(pose[1])
        if math.hypot(x - self._centre[0], y - self._centre[1]) < self._safe:
            return False
        margin = float(self.map.clearance(np.array([[x, y]]))[0]) - self.radius
        if margin > 1e-6:  # the whole circle about this centre is free water
            self._centre, self._safe = (x, y), margin - 1e-6
            return False
        return bool(self.map.footprint_collides(np.array([pose], float), self.length, self.beam)[0])
