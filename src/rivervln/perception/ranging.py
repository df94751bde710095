"""Ranges to a grounded target from its box alone (no fix): its box height against its category's
typical height, or its waterline on a flat water plane (camera height, focal length, level camera).

Frames: the box is normalised image coordinates (x0, y0, x1, y1, 0..1 from the top left); ranges are m
from the camera.
"""

from __future__ import annotations

import math

from rivervln.perception.grounding import Grounding
from rivervln.sensors import CameraModel
from rivervln.world.categories import IN_WATER_CATEGORIES

EDGE_CUT = 0.01  # a box within this of an image edge is cut by it
# Typical heights (m) above the water or bank of what a stop can name, for a range from box height.
TYPICAL_HEIGHT = {"building": 14.0, "house": 7.0, "tower": 25.0, "lighthouse": 18.0, "crane": 24.0, "dock": 1.0,
                  "moored_boat": 1.8, "buoy": 1.3, "bridge": 5.5, "light_gate": 3.2, "bridge_opening": 4.0}
CAMERA = CameraModel.network()
FY_PER_HEIGHT = 0.5 / math.tan(math.radians(CAMERA.vfov_deg) / 2)  # focal length in image heights (the camera's)


def estimated_range(g: Grounding) -> float:
    """Range (m) to the grounded target from its box height and its category's typical height
    (over-estimated when the box is cut by the image's top edge, close by: see :func:`uncut`)."""
    if not g.visible or g.detection is None:
        return math.inf
    height = max(g.box[3] - g.box[1], 1e-6)
    return TYPICAL_HEIGHT.get(g.detection.category, 5.0) * FY_PER_HEIGHT / height


def waterline_range(g: Grounding, camera: CameraModel = CAMERA) -> float:
    """Range (m) to where the grounded target meets the water, from its box's bottom edge below the horizon
    on a flat water plane (camera height and focal length; level camera). A box cut by the image's
    bottom edge is nearer than the nearest water in view; no box, or a bottom above the horizon, is inf."""
    if not g.visible:
        return math.inf
    below = g.box[3] - 0.5 - camera.mount.pitch * camera.fy / camera.height
    if g.box[3] >= 0.99:
        below = 0.5
    if below <= 0:
        return math.inf
    return camera.mount.z * (camera.fy / camera.height) / below


# what stands in the water and meets it at its box's bottom (a bridge's box bottom is its banks' or piers')
IN_WATER = (IN_WATER_CATEGORIES - {"bridge"}) | {"bridge_opening"}


def stands_in_water(g: Grounding) -> bool:
    return g.detection is not None and g.detection.category in IN_WATER


def target_range(g: Grounding) -> float:
    """Range (m) to the grounded target: from its waterline for what stands in the water (no typical
    height needed), else from its box height."""
    return waterline_range(g) if stands_in_water(g) else estimated_range(g)


def uncut(g: Grounding) -> bool:
    """The box is clear of the image's top and side edges, so its height is the object's."""
    return g.visible and g.box[1] > EDGE_CUT and g.box[0] > EDGE_CUT and g.box[2] < 1.0 - EDGE_CUT
