"""Shared state of the object-placement passes: ids, unique colours, and occupied ground."""

from __future__ import annotations

import numpy as np
import shapely

from rivervln.geometry import wrap_angle
from rivervln.world.branch import Branch, union_water
from rivervln.world.categories import COLORS, UNIQUE_COLOR_CATEGORIES
from rivervln.world.footprints import footprint
from rivervln.world.objects import WorldObject


class Placer:
    """Collects objects while guaranteeing unique (category, colour) pairs and non-overlap."""

    def __init__(self, rng: np.random.Generator, branches: list[Branch], family: str, spec: dict):
        self.rng = rng
        self.branches = branches
        self.family = family
        self.spec = spec
        self.objects: list[WorldObject] = []
        self._used_colors: dict[str, set[str]] = {}
        self._grounds: list[shapely.Geometry] = []
        self._centres: list[tuple[float, float]] = []
        self.water = union_water(branches)
        shapely.prepare(self.water)

    def next_id(self) -> int:
        return len(self.objects)

    def free_colors(self, category: str) -> list[str]:
        used = self._used_colors.get(category, set())
        return [c for c in COLORS if c not in used]

    def take_color(self, category: str, allowed: tuple[str, ...] = COLORS) -> str | None:
        """A colour for ``category``: unused in this world for unique-colour categories."""
        if category in UNIQUE_COLOR_CATEGORIES:
            choices = [c for c in self.free_colors(category) if c in allowed]
        else:
            choices = list(allowed)
        if not choices:
            return None
        color = str(choices[int(self.rng.integers(len(choices)))])
        self._used_colors.setdefault(category, set()).add(color)
        return color

    def ground_free(self, poly: shapely.Geometry, margin: float = 0.5) -> bool:
        """True if ``poly`` grown by ``margin`` touches no placed object's footprint."""
        if not self._grounds:
            return True
        c = np.array(self._centres)
        cx, cy = poly.centroid.x, poly.centroid.y
        near = np.nonzero(np.hypot(c[:, 0] - cx, c[:, 1] - cy) < 60.0)[0]
        grown = poly.buffer(margin, quad_segs=2)
        return not any(grown.intersects(self._grounds[i]) for i in near)

    def on_land(self, poly: shapely.Geometry, margin: float = 0.3) -> bool:
        return not poly.buffer(margin, quad_segs=2).intersects(self.water)

    def add(self, category: str, pose, size, *, shape: str = "default", attributes: dict | None = None,
            parent: int | None = None, branch: int = 0, s: float = 0.0, d: float = 0.0,
            geometry: dict | None = None, occupies_ground: bool = True) -> WorldObject:
        obj = WorldObject(self.next_id(), category, tuple(pose), tuple(size), shape, dict(attributes or {}),
                          parent, branch, float(s), float(d), dict(geometry or {}))
        self.objects.append(obj)
        if occupies_ground:
            self._grounds.append(footprint(obj))
            self._centres.append((obj.pose[0], obj.pose[1]))
        return obj

    def pose_on(self, branch: Branch, s: float, d: float, yaw_offset: float = 0.0) -> tuple[float, float, float]:
        """World pose at channel coordinates (s, d), yaw = downstream heading + ``yaw_offset``."""
        xy = branch.point_at(s, d)
        heading = branch.pose_at(s)[2]
        return float(xy[0]), float(xy[1]), wrap_angle(float(heading + yaw_offset))
