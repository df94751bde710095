"""Where a bridge's plane is, for a stop before it: ranged from its openings' waterlines.

A bridge seen close fills the view, so its box is cut by the image's sides and gives no bearing to
triangulate (:mod:`rivervln.perception.target_fix` skips cut boxes), and its box height gives a range
only through a guessed height (on the Val routes of seed 1 it reads 15 m at 21 m, which starts a stop
before the bridge 8 m early). Its openings stand in the water: the bottom of an opening's box is where
the water meets the arch's upstream face, so it ranges on the flat water plane
(:func:`rivervln.perception.ranging.waterline_range`). Each sighting puts the plane at that range plus
half a deck along the opening's bearing; a single opening's bottom edge jitters (one frame can read 72 m
at 21 m), so the plane is the median over the last few sightings, ordered by how far ahead of the
vessel's track each put it.

Frames: world REP-103 (x, y m; yaw rad counter-clockwise); the fix is reported in a vessel pose's body
frame (forward m, left m), as a :class:`~rivervln.perception.target_fix.TargetFix`.
"""

from __future__ import annotations

import math

import numpy as np

from rivervln.geometry import body_to_world_points, world_to_body_points
from rivervln.perception.grounding import Grounding
from rivervln.perception.ranging import waterline_range
from rivervln.perception.target_fix import TargetFix
from rivervln.sensors import CameraModel

# m from where an opening's waterline ranges to the bridge's plane: about half a deck (the world
# generator draws a deck 3-7 m thick along the channel, rivervln.world.blocks); 3.0 puts the goal inside
# the stop-before zone for 0.92 of the estimates on the Train routes of dataset seeds 0-2 (210 estimates,
# 17 routes, expert driving), 2.5 for 0.89: `python scripts/fit_plane_range.py --split train --seed S`
HALF_DECK = 3.0
PLANE_RANGE = (3.0, 40.0)  # m: the waterline ranges trusted (nearer, the box's bottom leaves the view)
PLANE_SAMPLES = 5  # the newest sightings whose median is the plane


class PlaneRanger:
    """Collects one plane sighting per observation of a grounded bridge's openings; :meth:`fix` gives
    their median."""

    def __init__(self, camera: CameraModel | None = None):
        self.camera = camera or CameraModel.network()
        self._tan_per_x = self.camera.width / self.camera.fx
        self.reset()

    def reset(self) -> None:
        self._samples: list[tuple[float, np.ndarray]] = []  # (m along the track, world point)

    def add(self, pose, odometer: float, openings: list[Grounding]) -> None:
        """One observation: the vessel ``pose`` (world x, y, yaw), its ``odometer`` (m of travel) and the
        openings detected under the grounded bridge (their nearest waterline is the face)."""
        ranged = [(waterline_range(o), o) for o in openings if o.visible]
        ranged = [(r, o) for r, o in ranged if PLANE_RANGE[0] <= r <= PLANE_RANGE[1]]
        if not ranged:
            return
        r, o = min(ranged, key=lambda item: item[0])
        pose = np.asarray(pose, float)[:3]
        m = self.camera.mount
        origin = body_to_world_points(pose, np.array([[m.x, m.y]]))[0]
        bearing = math.atan((0.5 - (o.box[0] + o.box[2]) / 2) * self._tan_per_x)
        reach = r + HALF_DECK
        heading = float(pose[2]) + bearing
        point = origin + reach * np.array([math.cos(heading), math.sin(heading)])
        self._samples.append((odometer + reach * math.cos(bearing), point))
        del self._samples[:-PLANE_SAMPLES]

    def fix(self, pose) -> TargetFix | None:
        """The plane's median sighting in ``pose``'s body frame (its world point too); None unseen."""
        if not self._samples:
            return None
        ordered = sorted(self._samples, key=lambda item: item[0])
        point = ordered[len(ordered) // 2][1]
        fwd, left = world_to_body_points(np.asarray(pose, float)[:3], point[None])[0]
        return TargetFix(float(fwd), float(left), 0.0, len(self._samples), (float(point[0]), float(point[1])))
