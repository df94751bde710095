"""The World: branches of water, the objects in and beside it, and the queries on them."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import shapely

from rivervln.world.branch import Branch, union_water
from rivervln.world.categories import CATEGORIES

if TYPE_CHECKING:
    from rivervln.world.queries import OccupancyGrid, WaterMap

SCHEMA_NAME = "rivervln.world"
SCHEMA_VERSION = 1


@dataclass(frozen=True, eq=False)
class WorldObject:
    """One object instance.

    Attributes:
        id: unique in the world.
        category: one of the 16 categories.
        pose: ``[x, y, yaw]`` world frame (m, rad); the object's own x axis points along ``yaw``.
            Bridges, openings and gates face downstream; bank objects face the water.
        size: ``[length, width, height]`` (m) along the object's x, y and z axes.
        shape: a style name the renderer understands (e.g. "arch", "truss", "pine").
        attributes: language-facing attributes: ``color``, ``side``, ``direction``, ``count``, ...
        parent: the id of the object this one belongs to (an opening's bridge), or None.
        branch: the id of the branch it stands on or beside.
        s: along-track position (m) on that branch; d: lateral offset (m), + left.
        geometry: shape-specific parameters in the object's frame (piers, posts, ...).
    """

    id: int
    category: str
    pose: tuple[float, float, float]
    size: tuple[float, float, float]
    shape: str = "default"
    attributes: dict = field(default_factory=dict)
    parent: int | None = None
    branch: int = 0
    s: float = 0.0
    d: float = 0.0
    geometry: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.category not in CATEGORIES:
            raise ValueError(f"unknown object category {self.category!r}; expected one of {CATEGORIES}")
        object.__setattr__(self, "pose", tuple(float(v) for v in self.pose))
        object.__setattr__(self, "size", tuple(float(v) for v in self.size))

    @property
    def xy(self) -> np.ndarray:
        return np.array(self.pose[:2])

    def to_dict(self) -> dict:
        return {
            "id": self.id, "category": self.category, "pose": list(self.pose), "size": list(self.size),
            "shape": self.shape, "attributes": dict(self.attributes), "parent": self.parent,
            "branch": self.branch, "s": self.s, "d": self.d, "geometry": dict(self.geometry),
        }

    @classmethod
    def from_dict(cls, data: dict) -> WorldObject:
        return cls(
            id=int(data["id"]), category=data["category"], pose=tuple(data["pose"]),
            size=tuple(data["size"]), shape=data.get("shape", "default"),
            attributes=dict(data.get("attributes", {})), parent=data.get("parent"),
            branch=int(data.get("branch", 0)), s=float(data.get("s", 0.0)), d=float(data.get("d", 0.0)),
            geometry=dict(data.get("geometry", {})),
        )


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
        from rivervln.world.queries import WaterMap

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
        from rivervln.world.queries import HULL_BEAM, HULL_LENGTH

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
