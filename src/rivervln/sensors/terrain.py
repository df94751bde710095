"""Banks with terrain relief, the water plane, and a distant skirt of hills (world frame, z up, m).

The height field is a function of the distance to the water: a river bed below z = 0, a bank that
rises over a few metres to the family's bank height (a quay in town, a low bank in the country), and
gentle seeded hills further inland. ``height_at`` lets bank objects stand on it.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy import ndimage

from rivervln.sensors.mesh import MATERIAL_WATER, MeshBuilder
from rivervln.world import World

BANK_HEIGHT = {"urban": 1.8, "rural": 0.9, "industrial": 1.5}  # m above the water
GROUND_COLORS = {  # (shore, near bank, inland)
    "urban": ((0.45, 0.42, 0.36), (0.52, 0.52, 0.50), (0.36, 0.46, 0.26)),
    "rural": ((0.50, 0.45, 0.32), (0.30, 0.45, 0.20), (0.26, 0.40, 0.18)),
    "industrial": ((0.42, 0.40, 0.36), (0.46, 0.45, 0.42), (0.38, 0.42, 0.28)),
}
MARGIN = 70.0  # m of terrain beyond the world's bounds
SKIRT = 2500.0  # m, radius the distant hills reach out to


class Terrain:
    """The height field of one world, on a ``resolution`` m grid."""

    def __init__(self, world: World, resolution: float = 4.0):
        self.world = world
        self.res = float(resolution)
        xmin, ymin, xmax, ymax = world.bounds
        self.x0, self.y0 = xmin - MARGIN, ymin - MARGIN
        nx = int(math.ceil((xmax - xmin + 2 * MARGIN) / self.res)) + 1
        ny = int(math.ceil((ymax - ymin + 2 * MARGIN) / self.res)) + 1
        gx, gy = np.meshgrid(self.x0 + np.arange(nx) * self.res, self.y0 + np.arange(ny) * self.res)
        water = shapely.contains_xy(world.water, gx, gy)
        dist_out = ndimage.distance_transform_edt(~water) * self.res
        dist_in = ndimage.distance_transform_edt(water) * self.res
        rng = np.random.default_rng(world.seed + 7919)
        relief = np.zeros_like(gx)
        for _ in range(4):
            k = rng.uniform(0.01, 0.04)
            a = rng.uniform(0, 2 * np.pi)
            relief += rng.uniform(0.6, 1.6) * np.sin(k * (np.cos(a) * gx + np.sin(a) * gy) + rng.uniform(0, 6.3))
        relief = 2.0 + relief
        bank = BANK_HEIGHT.get(world.family, 1.2)
        rise = np.clip(dist_out / 4.0, 0.0, 1.0)
        inland = np.clip((dist_out - 12.0) / 40.0, 0.0, 1.0)
        land = bank * (rise * rise * (3 - 2 * rise)) + relief * inland
        self.heights = np.where(water, -0.8 - np.minimum(dist_in, 6.0) * 0.25, land)
        self.dist_out = dist_out
        self.shape = (ny, nx)
        self.coarse = self._coarse_blocks()

    def height_at(self, x: float, y: float) -> float:
        """Terrain height (m) at a world point, bilinear; 0 outside the grid."""
        fx, fy = (x - self.x0) / self.res, (y - self.y0) / self.res
        j, i = int(math.floor(fx)), int(math.floor(fy))
        ny, nx = self.shape
        if i < 0 or j < 0 or i >= ny - 1 or j >= nx - 1:
            return 0.0
        tx, ty = fx - j, fy - i
        h = self.heights
        low = h[i, j] * (1 - tx) + h[i, j + 1] * tx
        high = h[i + 1, j] * (1 - tx) + h[i + 1, j + 1] * tx
        return float(low * (1 - ty) + high * ty)

    def ground_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """The ground as an indexed, smooth-shaded mesh: vertices (N, 10) float32 (the MeshBuilder
        layout) and triangle indices (M,) uint32. Cells wholly under water are left out."""
        ny, nx = self.shape
        gx, gy = np.meshgrid(*self._axes())
        h = self.heights
        dzdx = np.gradient(h, self.res, axis=1)
        dzdy = np.gradient(h, self.res, axis=0)
        normals = np.stack([-dzdx, -dzdy, np.ones_like(h)], -1)
        normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
        shore, near, inland = (np.array(col) for col in GROUND_COLORS.get(self.world.family, GROUND_COLORS["rural"]))
        d = self.dist_out[..., None]
        col = np.where(d < 3.0, shore, np.where(d < 15.0, near, inland))
        rng = np.random.default_rng(self.world.seed + 104729)
        col = col * rng.uniform(0.92, 1.08, size=(ny, nx, 1))
        verts = np.concatenate([np.stack([gx, gy, h], -1), normals, col, np.zeros((ny, nx, 1))], -1)
        idx = np.arange(ny * nx).reshape(ny, nx)
        coarse = self.coarse
        fine_cell = ~np.repeat(np.repeat(coarse, 2, 0), 2, 1)
        fine_cell = np.pad(fine_cell, ((0, ny - 1 - fine_cell.shape[0]), (0, nx - 1 - fine_cell.shape[1])),
                           constant_values=True)
        a, b, c, e = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
        top = np.max(np.stack([h[:-1, :-1], h[:-1, 1:], h[1:, 1:], h[1:, :-1]]), 0)
        keep = (top > -0.3) & fine_cell  # cells wholly under water are hidden by the water surface
        tris = [np.stack([a, b, c], -1)[keep], np.stack([a, c, e], -1)[keep]]
        by, bx = coarse.shape
        ca, cb = idx[0:2 * by:2, 0:2 * bx:2], idx[0:2 * by:2, 2:2 * bx + 1:2]
        cc, ce = idx[2:2 * by + 1:2, 2:2 * bx + 1:2], idx[2:2 * by + 1:2, 0:2 * bx:2]
        tris += [np.stack([ca, cb, cc], -1)[coarse], np.stack([ca, cc, ce], -1)[coarse]]
        return verts.reshape(-1, 10).astype(np.float32), np.concatenate(tris).reshape(-1).astype(np.uint32)

    def _coarse_blocks(self) -> np.ndarray:
        """2x2-cell blocks far from the water (drawn as two triangles instead of eight); the heights of
        the fine vertices on their edges are set onto the coarse edges so no cracks open."""
        ny, nx = self.shape
        by, bx = (ny - 1) // 2, (nx - 1) // 2
        d = self.dist_out[: 2 * by + 1, : 2 * bx + 1]
        near = np.minimum.reduceat(np.minimum.reduceat(d, np.arange(0, 2 * by, 2), 0), np.arange(0, 2 * bx, 2), 1)
        coarse = near[:by, :bx] > 24.0
        h = self.heights
        r, cl = (2 * v for v in np.nonzero(coarse))  # edge midpoints depend only on (unchanged) corners
        h[r, cl + 1] = (h[r, cl] + h[r, cl + 2]) / 2
        h[r + 2, cl + 1] = (h[r + 2, cl] + h[r + 2, cl + 2]) / 2
        h[r + 1, cl] = (h[r, cl] + h[r + 2, cl]) / 2
        h[r + 1, cl + 2] = (h[r, cl + 2] + h[r + 2, cl + 2]) / 2
        return coarse

    def build_hills(self, mb: MeshBuilder) -> None:
        """Add the distant hills (object id 0) to ``mb``."""
        mb.object_id = 0
        xs, ys = self._axes()
        inland = np.array(GROUND_COLORS.get(self.world.family, GROUND_COLORS["rural"])[2])
        self._skirt(mb, xs, ys, inland)

    def build_water(self, mb: MeshBuilder) -> None:
        """Add the water plane (z = 0, object id 0, out to past the hills) to ``mb``."""
        mb.object_id = 0
        xs, ys = self._axes()
        big = SKIRT * 1.2
        cx, cy = (xs[0] + xs[-1]) / 2, (ys[0] + ys[-1]) / 2
        water = np.array([[[cx - big, cy - big, 0.0], [cx + big, cy - big, 0.0], [cx + big, cy + big, 0.0],
                           [cx - big, cy + big, 0.0]]])
        mb.quads(water, (0.2, 0.3, 0.35), MATERIAL_WATER)

    def _axes(self) -> tuple[np.ndarray, np.ndarray]:
        ny, nx = self.shape
        return self.x0 + np.arange(nx) * self.res, self.y0 + np.arange(ny) * self.res

    def _skirt(self, mb: MeshBuilder, xs: np.ndarray, ys: np.ndarray, color: np.ndarray) -> None:
        """Hills from the grid's edge out to the horizon, so no sky shows below it."""
        h = self.heights
        ring = np.concatenate([
            np.stack([xs, np.full_like(xs, ys[0]), h[0, :]], -1),
            np.stack([np.full_like(ys, xs[-1]), ys, h[:, -1]], -1)[1:],
            np.stack([xs[::-1], np.full_like(xs, ys[-1]), h[-1, ::-1]], -1)[1:],
            np.stack([np.full_like(ys, xs[0]), ys[::-1], h[::-1, 0]], -1)[1:],
        ])[::4]
        ring = np.concatenate([ring, ring[:1]])
        centre = np.array([(xs[0] + xs[-1]) / 2, (ys[0] + ys[-1]) / 2])
        out = ring.copy()
        direction = ring[:, :2] - centre
        direction /= np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-9)
        out[:, :2] = centre + direction * SKIRT
        out[:, 2] = 25.0
        quads = np.stack([ring[:-1], ring[1:], out[1:], out[:-1]], 1)
        mb.quads(quads, color * 0.8)
