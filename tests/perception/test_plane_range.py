"""A stop before a bridge: its plane ranged from its openings' waterlines."""

import math

import numpy as np
import pytest

from rivervln.perception import PhaseManager, PhaseManagerConfig
from rivervln.perception.grounding import Grounding
from rivervln.perception.plane_range import HALF_DECK, PlaneRanger
from rivervln.perception.ranging import TYPICAL_HEIGHT, waterline_range
from rivervln.sensors import CameraModel, Detection
from rivervln.tasks.plan import PhasePlan, steps_for_goal

CAMERA = CameraModel.network()
SIZE = (512, 288)


def detection(category, box_norm):
    return Detection(category, {}, tuple(np.multiply(box_norm, [*SIZE, *SIZE])), 0.9, None, SIZE)


def opening_box(rng, cx=0.5, half=0.08):
    """An opening's normalised box whose bottom edge lies on the water ``rng`` m ahead (a level camera)."""
    below = CAMERA.mount.z * (CAMERA.fy / CAMERA.height) / rng
    y1 = 0.5 + CAMERA.mount.pitch * CAMERA.fy / CAMERA.height + below
    return (cx - half, max(0.0, y1 - 0.15), cx + half, min(y1, 0.98))


def test_the_plane_is_the_median_of_the_last_sightings():
    ranger = PlaneRanger()
    assert ranger.fix((0.0, 0.0, 0.0)) is None
    faces = [22.0, 22.0, 39.0, 22.0, 22.0]  # m from the start; one frame's bottom edge jumped
    for k, face in enumerate(faces):
        box = opening_box(face - k)  # the vessel moved k m toward the face
        g = Grounding(True, box, detection=detection("bridge_opening", box))
        assert waterline_range(g) == pytest.approx(face - k, rel=1e-6)
        ranger.add((float(k), 0.0, 0.0), float(k), [g])
    fix = ranger.fix((4.0, 0.0, 0.0))
    assert fix is not None and fix.rays == len(faces)
    mount_x = CAMERA.mount.x
    assert fix.world[0] == pytest.approx(22.0 + HALF_DECK + mount_x, abs=1.5), "the outlier moved the plane"
    ranger.add((5.0, 0.0, 0.0), 5.0, [Grounding(True, opening_box(1.0), detection=detection("bridge_opening",
                                                                                          opening_box(1.0)))])
    assert ranger.fix((5.0, 0.0, 0.0)).rays == len(faces), "a range nearer than trusted is not a sighting"


def test_a_stop_before_a_bridge_aims_at_its_plane_from_the_waterlines():
    """A bridge seen close fills the view (its box cut by the image's sides: no triangulated fix); the
    stop's fix is the plane ranged from the openings under it."""
    plane_x = 40.0
    pm = PhaseManager(PhasePlan("Stop before the bridge.", tuple(steps_for_goal("stop-before-target", "bridge", {}))),
                      PhaseManagerConfig.per_metre())
    seen_in_stop = None
    for k in range(30):
        face = plane_x - HALF_DECK - k - CAMERA.mount.x
        if face < 4.0:
            break
        op = opening_box(face)
        height = TYPICAL_HEIGHT["bridge"] * 0.5 / math.tan(math.radians(30)) / (plane_x - k)
        bridge = (0.0, max(0.0, op[3] - height), 1.0, min(1.0, op[3] + 0.01))
        pm.update([detection("bridge", bridge), detection("bridge_opening", op)], 1.0, 0.0, (float(k), 0.0))
        if pm.phase == "stop-before-target":
            seen_in_stop = pm.stop_fix()
    assert seen_in_stop is not None and seen_in_stop.world[0] == pytest.approx(plane_x, abs=1.0)
