"""The World: branches of water, the objects in and beside it, and the queries on them."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import shapely

from rivervln.world.branch import Branch, union_water
from rivervln.world.objects import WorldObject
from rivervln.world.queries import HULL_BEAM, HULL_LENGTH, OccupancyGrid, WaterMap

SCHEMA_NAME = "rivervln.world"
SCHEMA_VERSION = 1


@dataclass(frozen=True, eq=False)
class World:
    """A procedural river world (immutable). Frames: world frame, x east-ish, y north-ish, metres.

    ``start_pose`` is the vessel's default start on the trunk, facing downstream.
    """

    seed: int
    family: str
    branches: tuple[Branch, ...]
    objects: tuple[WorldObject, ...]
    start_pose: tuple[float, float, float]
    options: dict = field(default_factory=dict)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, World) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash((self.seed, self.family, len(self.objects)))

    # --- structure -------------------------------------------------------------------------
    def branch(self, branch_id: int) -> Branch:
        for b in self.branches:
            if b.id == branch_id:
                return b
        raise KeyError(f"world has no branch {branch_id}; branches are {[b.id for b in self.branches]}")

    def object(self, object_id: int) -> WorldObject:
        try:
            return self._objects_by_id[object_id]
        except KeyError:
            raise KeyError(f"world has no object {object_id}") from None

    @cached_property
    def _objects_by_id(self) -> dict[int, WorldObject]:
        return {o.id: o for o in self.objects}

    def objects_of(self, category: str, **attributes) -> list[WorldObject]:
        """Objects of ``category`` whose attributes include all of ``attributes``."""
        return [o for o in self.objects if o.category == category
                and all(o.attributes.get(k) == v for k, v in attributes.items())]

    def children(self, object_id: int) -> list[WorldObject]:
        return [o for o in self.objects if o.parent == object_id]

    def lineage(self, branch_id: int) -> list[int]:
        """Branch ids from the trunk down to ``branch_id`` (the branches a vessel sails through)."""
        ids = [branch_id]
        while self.branch(ids[-1]).parent is not None:
            ids.append(self.branch(ids[-1]).parent)
        return ids[::-1]

    def centerline(self, branch_id: int) -> np.ndarray:
        """The (N, 2) centerline from the trunk's start to the end of ``branch_id``, downstream."""
        parts = [self.branch(i).points for i in self.lineage(branch_id)]
        return np.concatenate([parts[0]] + [p[1:] for p in parts[1:]])

    def leaves(self) -> list[int]:
        """Ids of the branches that end the network (no branch forks from them)."""
        parents = {b.parent for b in self.branches}
        return [b.id for b in self.branches if b.id not in parents]

    @property
    def channel_length(self) -> float:
        """Total centerline length (m) of all branches."""
        return float(sum(b.length for b in self.branches))

    @cached_property
    def water(self) -> shapely.Geometry:
        """Union of the branches' water polygons (m, world frame)."""
        return union_water(self.branches)

    @cached_property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of everything in the world, with a 20 m margin."""
        pts = [self.water.bounds] + [(o.pose[0], o.pose[1], o.pose[0], o.pose[1]) for o in self.objects]
        arr = np.array(pts)
        return (float(arr[:, 0].min() - 20), float(arr[:, 1].min() - 20),
                float(arr[:, 2].max() + 20), float(arr[:, 3].max() + 20))

    # --- spatial queries (delegated to one cached WaterMap) --------------------------------
    @cached_property
    def map(self) -> WaterMap:
        return WaterMap(self)

    def in_water(self, points) -> np.ndarray:
        """True where a world point ``(..., 2)`` is navigable water (inside water, outside obstacles)."""
        return self.map.in_water(points)

    def clearance(self, points) -> np.ndarray:
        """Distance (m) from world points ``(..., 2)`` to the nearest bank or obstacle; 0 if not in water."""
        return self.map.clearance(points)

    def occupancy_grid(self, resolution: float = 0.5, inflate: float = 0.0) -> OccupancyGrid:
        """Occupancy grid of the world (True = blocked), cells of ``resolution`` m, obstacles grown by
        ``inflate`` m."""
        return self.map.occupancy_grid(resolution, inflate)

    def footprint_collides(self, poses_world, length: float | None = None, beam: float | None = None) -> np.ndarray:
        """True where a vessel rectangle (length x beam m, centred on the pose; default the Otter's hull,
        ``world.queries.HULL_LENGTH`` x ``HULL_BEAM``) touches a bank or obstacle."""
        return self.map.footprint_collides(poses_world, HULL_LENGTH if length is None else length,
                                           HULL_BEAM if beam is None else beam)

    # --- serialisation ----------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "schema": SCHEMA_NAME,
            "version": SCHEMA_VERSION,
            "seed": self.seed,
            "family": self.family,
            "options": dict(self.options),
            "start_pose": list(self.start_pose),
            "branches": [b.to_dict() for b in self.branches],
            "objects": [o.to_dict() for o in self.objects],
        }
