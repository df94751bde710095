"""River current fields: world-frame water velocity (m/s) at a world point (m).

``RiverCurrent`` flows downstream along the nearest branch, strongest mid-channel with a parabolic
cross-channel profile v(d) = v_max (1 − (2d/w)²), zero on the banks. It is sampled once onto a
grid so that a lookup in the dynamics loop is a bilinear interpolation in plain Python.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import shapely

from rivervln.errors import ConfigError
from rivervln.world import World

MAX_CONFIGURABLE_CURRENT = 0.5  # m/s, the strongest current a RiverCurrent may be configured with


class CurrentField(Protocol):
    def velocity(self, x: float, y: float) -> tuple[float, float]: ...


class NoCurrent:
    def velocity(self, x: float, y: float) -> tuple[float, float]:
        return 0.0, 0.0


class UniformCurrent:
    """The same world-frame current everywhere."""

    def __init__(self, vx: float, vy: float):
        self.vx, self.vy = float(vx), float(vy)

    def velocity(self, x: float, y: float) -> tuple[float, float]:
        return self.vx, self.vy


class RiverCurrent:
    """Downstream current along the world's branches, sampled on a ``resolution`` m grid."""

    def __init__(self, world: World, max_speed: float = 0.3, resolution: float = 2.0):
        if not 0.0 <= max_speed <= MAX_CONFIGURABLE_CURRENT:
            raise ConfigError(f"current max_speed must be in [0, {MAX_CONFIGURABLE_CURRENT}] m/s; got {max_speed}")
        self.max_speed = float(max_speed)
        xmin, ymin, xmax, ymax = world.bounds
        self.x0, self.y0, self.res = xmin, ymin, float(resolution)
        nx = int(math.ceil((xmax - xmin) / resolution)) + 1
        ny = int(math.ceil((ymax - ymin) / resolution)) + 1
        gx, gy = np.meshgrid(xmin + np.arange(nx) * resolution, ymin + np.arange(ny) * resolution)
        vx = np.zeros((ny, nx))
        vy = np.zeros((ny, nx))
        inside = shapely.contains_xy(world.water, gx, gy)
        pts = np.stack([gx[inside], gy[inside]], -1)
        best = np.full(len(pts), np.inf)
        bvx = np.zeros(len(pts))
        bvy = np.zeros(len(pts))
        for branch in world.branches:
            s, d = branch.project(pts)
            half = branch.width_at(s) / 2.0
            rel = np.abs(d) / half
            heading = np.interp(s, branch.s, branch.unwrapped_headings)
            mag = self.max_speed * np.clip(1.0 - rel ** 2, 0.0, 1.0)
            take = rel < best
            best = np.where(take, rel, best)
            bvx = np.where(take, mag * np.cos(heading), bvx)
            bvy = np.where(take, mag * np.sin(heading), bvy)
        vx[inside], vy[inside] = bvx, bvy
        self._vx = vx.tolist()
        self._vy = vy.tolist()
        self._nx, self._ny = nx, ny

    def velocity(self, x: float, y: float) -> tuple[float, float]:
        fx = (x - self.x0) / self.res
        fy = (y - self.y0) / self.res
        i, j = int(math.floor(fy)), int(math.floor(fx))
        if i < 0 or j < 0 or i >= self._ny - 1 or j >= self._nx - 1:
            return 0.0, 0.0
        ty, tx = fy - i, fx - j
        r0x, r1x = self._vx[i], self._vx[i + 1]
        r0y, r1y = self._vy[i], self._vy[i + 1]
        vx = (r0x[j] * (1 - tx) + r0x[j + 1] * tx) * (1 - ty) + (r1x[j] * (1 - tx) + r1x[j + 1] * tx) * ty
        vy = (r0y[j] * (1 - tx) + r0y[j + 1] * tx) * (1 - ty) + (r1y[j] * (1 - tx) + r1y[j + 1] * tx) * ty
        return vx, vy
