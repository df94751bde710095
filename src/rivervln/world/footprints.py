"""Ground footprints of objects (shapely polygons, world frame, metres).

``footprint(obj)`` is the whole ground outline (used to keep objects apart while placing them);
``obstacle_parts(obj)`` are the parts that block the vessel in the water: a bridge's piers, a gate's
posts, a buoy, a dock, a boat's hull. A bridge deck and an opening's aperture block nothing.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from rivervln.geometry import body_to_world_points
from rivervln.world.objects import WorldObject

ROUND_CATEGORIES = frozenset({"buoy", "barrel", "tree", "lamp_post", "tower", "lighthouse"})


def rectangle(pose_world, length: float, width: float) -> shapely.Polygon:
    """A rectangle centred on ``pose_world`` with ``length`` along its yaw and ``width`` across."""
    hl, hw = length / 2.0, width / 2.0
    corners = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    return shapely.Polygon(body_to_world_points(np.asarray(pose_world, float), corners))


def disc(xy, radius: float, segments: int = 12) -> shapely.Polygon:
    a = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    return shapely.Polygon(np.stack([xy[0] + radius * np.cos(a), xy[1] + radius * np.sin(a)], -1))


def rock_outline(obj: WorldObject) -> shapely.Polygon:
    radii = np.asarray(obj.geometry.get("radii", [obj.size[0] / 2.0] * 8), float)
    a = np.linspace(0.0, 2.0 * math.pi, len(radii), endpoint=False) + obj.pose[2]
    return shapely.Polygon(np.stack([obj.pose[0] + radii * np.cos(a), obj.pose[1] + radii * np.sin(a)], -1))


def footprint(obj: WorldObject) -> shapely.Polygon:
    """The object's whole ground outline."""
    if obj.category == "rock":
        return rock_outline(obj)
    if obj.category in ROUND_CATEGORIES:
        return disc(obj.pose[:2], max(obj.size[0], obj.size[1]) / 2.0)
    return rectangle(obj.pose, obj.size[0], obj.size[1])


def obstacle_parts(obj: WorldObject) -> list[shapely.Polygon]:
    """Polygons of the object that block the vessel in the water."""
    c = obj.category
    if c == "bridge":
        thickness = obj.size[0] + 0.5
        return [rectangle(_local_pose(obj, 0.0, y), thickness, w) for y, w in obj.geometry.get("piers", [])]
    if c == "light_gate":
        r = obj.geometry.get("post_radius", 0.25)
        return [disc(_local_pose(obj, 0.0, y)[:2], r) for y in obj.geometry.get("posts", [])]
    if c in ("buoy", "barrel", "rock", "dock", "moored_boat"):
        return [footprint(obj)]
    return []


def _local_pose(obj: WorldObject, x: float, y: float) -> np.ndarray:
    p = np.asarray(obj.pose, float)
    xy = body_to_world_points(p, np.array([x, y]))
    return np.array([xy[0], xy[1], p[2]])
