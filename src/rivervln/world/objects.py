"""One object of a world: its category, pose, size, shape, attributes and where it stands."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rivervln.world.categories import CATEGORIES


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
