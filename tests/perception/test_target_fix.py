"""Bearing-only triangulation of the grounded target, and what the phase manager and the policy make of it."""

import math

import numpy as np
import pytest

from rivervln.errors import ConfigError
from rivervln.perception import PhaseManager, PhaseManagerConfig
from rivervln.perception.target_fix import FIX_SIZE, TargetFix, TargetLocator, with_fix
from rivervln.policies.configuration import BASE_GROUNDING_DIM
from rivervln.policies.registry import config_of
from rivervln.sensors import CameraModel, Detection
from rivervln.tasks.plan import PhasePlan, steps_for_goal

CAMERA = CameraModel.network()
LANDMARK = np.array([80.0, 18.0])  # world (m): a tower 18 m left of a track along +x


def box_of(pose, centre=LANDMARK, half_width=2.0, height=20.0):
    """The normalised box of an upright block (2 x half_width wide, ``height`` tall) seen from ``pose``."""
    cx, cy = centre
    corners = np.array([[cx + dx, cy + dy, z] for dx in (-half_width, half_width) for dy in (-half_width, half_width)
                        for z in (0.0, height)])
    px, depth = CAMERA.project(np.asarray(pose, float), corners)
    if (depth <= CAMERA.near).any():
        return None
    x0, y0 = px.min(0) / (CAMERA.width, CAMERA.height)
    x1, y1 = px.max(0) / (CAMERA.width, CAMERA.height)
    box = (max(x0, 0.0), max(y0, 0.0), min(x1, 1.0), min(y1, 1.0))
    return box if box[2] > box[0] and box[0] < 1.0 and box[2] > 0.0 else None


def track(n=60, start=0.0, yaw=0.0):
    return [np.array([start + k * math.cos(yaw), k * math.sin(yaw), yaw]) for k in range(n)]


def test_triangulates_a_landmark_from_a_straight_track():
    loc = TargetLocator()
    fixes = []
    for pose in track(50):
        loc.add(pose, box_of(pose))
        fixes.append(loc.fix(pose))
    assert fixes[1] is None, "two rays are not a fix"
    final = fixes[-1]
    assert final is not None and final.rays >= 40
    pose = track(50)[-1]
    assert final.forward == pytest.approx(LANDMARK[0] - pose[0] - 0.0, abs=1.0)
    assert final.left == pytest.approx(LANDMARK[1], abs=0.5)
    first = next(i for i, f in enumerate(fixes) if f is not None)
    assert first > 2, "a fix waits for the bearings to spread"


def test_no_fix_from_parallel_rays_or_cut_boxes():
    loc = TargetLocator()
    far = np.array([2000.0, 0.0])  # dead ahead and far: the bearings never spread
    for pose in track(30):
        loc.add(pose, box_of(pose, far, 5.0, 30.0))
    assert loc.fix(track(30)[-1]) is None
    loc.reset()
    for pose in track(30):
        loc.add(pose, (0.0, 0.3, 0.2, 0.6))  # touches the left edge: its centre is not the object's
    assert loc.fix(track(30)[-1]) is None


def test_a_wrong_detection_is_outvoted():
    loc = TargetLocator()
    poses = track(45)
    for k, pose in enumerate(poses):
        loc.add(pose, (0.8, 0.4, 0.85, 0.5) if k == 30 else box_of(pose))  # one confused box on the right
    fix = loc.fix(poses[-1])
    assert fix is not None and fix.left == pytest.approx(LANDMARK[1], abs=0.8)


def test_fix_vector_and_its_place_in_g_t():
    fix = TargetFix(15.0, -6.0, 0.2, 12)
    assert fix.vector().tolist() == pytest.approx([0.5, -0.2, 1.0])
    g = np.arange(BASE_GROUNDING_DIM, dtype=np.float32)
    out = with_fix(g, fix)
    assert out.size == BASE_GROUNDING_DIM + FIX_SIZE
    assert out[-3:].tolist() == g[-3:].tolist(), "the ids the policy embeds stay last"
    assert out[-6:-3].tolist() == pytest.approx([0.5, -0.2, 1.0])
    assert with_fix(g, None)[-6:-3].tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(ConfigError, match="grounding_dim"):
        config_of("pgt-nav", target_fix=True)
    with pytest.raises(ConfigError, match="use_grounding"):
        config_of("no-grounding", target_fix=True, grounding_dim=BASE_GROUNDING_DIM + 3)


def stop_near_plan():
    steps = steps_for_goal("stop-near-target", "tower", {})
    return PhasePlan("Stop near the tower.", tuple(steps))


@pytest.mark.parametrize("positions", [True, False])
def test_stop_near_begins_abreast_with_a_fix(positions):
    """With the vessel's positions the manager triangulates the tower and begins the stop about
    ``stop_near_ahead`` m before it; without them it falls back to the range from box height."""
    cfg = PhaseManagerConfig.per_metre()
    pm = PhaseManager(stop_near_plan(), cfg)
    entry = None
    for pose in track(80):
        box = box_of(pose)
        dets = [] if box is None else [Detection("tower", {}, tuple(np.multiply(box, [512, 288, 512, 288])), 0.9,
                                                  None, (512, 288))]
        pm.update(dets, 1.0, float(pose[2]), pose[:2] if positions else None)
        if entry is None and pm.phase == "stop-near-target":
            entry = pose
    assert entry is not None
    ahead = LANDMARK[0] - entry[0]
    if positions:
        assert cfg.stop_near_ahead - 2 <= ahead <= cfg.stop_near_ahead + cfg.min_age, ahead
        assert pm.fix is not None
    else:
        assert pm.fix is None


def test_the_box_edges_place_a_long_building_where_its_box_centre_does_not():
    """A 20 m x 8 m building beside a track: its box centre's rays meet upstream of it (the face toward
    the vessel widens the box on that side); the two edges' rays meet at two corners whose midpoint is
    the centre."""
    from rivervln.perception.target_fix import EdgeLocator

    centre = np.array([70.0, 16.0])
    corners = np.array([[centre[0] + dx, centre[1] + dy, z] for dx in (-10.0, 10.0) for dy in (-4.0, 4.0)
                        for z in (0.0, 10.0)])

    def box(pose):
        px, depth = CAMERA.project(np.asarray(pose, float), corners)
        x0, y0 = px.min(0) / (CAMERA.width, CAMERA.height)
        x1, y1 = px.max(0) / (CAMERA.width, CAMERA.height)
        return (x0, max(y0, 0.0), x1, min(y1, 1.0)) if (depth > CAMERA.near).all() and 0.0 < x0 and x1 < 1.0 else None

    centres, edges = TargetLocator(max_bearing=math.radians(30)), EdgeLocator(max_bearing=math.radians(30))
    poses = track(45)
    for pose in poses:
        b = box(pose)
        if b is not None:
            centres.add(pose, b)
            edges.add(pose, b)
    by_centre, by_edges = centres.fix(poses[-1]), edges.fix(poses[-1])
    assert by_centre is not None and by_edges is not None
    along_centre, along_edges = by_centre.world[0] - centre[0], by_edges.world[0] - centre[0]
    assert along_centre < -3.0, "the box centre's fix lies upstream"
    assert abs(along_edges) < 1.5 and abs(by_edges.world[1] - centre[1]) < 2.0, (by_edges.world, centre)
    edges.reset()
    assert edges.fix(poses[-1]) is None
