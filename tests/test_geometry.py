import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rivervln import geometry as g

coord = st.floats(-500, 500, allow_nan=False)
angle = st.floats(-20, 20, allow_nan=False)
pose = st.tuples(coord, coord, angle).map(np.array)
small_inc = st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3)).map(np.array)


def close_pose(a, b, tol=1e-6):
    a, b = np.asarray(a), np.asarray(b)
    assert np.allclose(a[..., :2], b[..., :2], atol=tol)
    assert np.allclose(np.abs(g.wrap_angle(a[..., 2] - b[..., 2])), 0, atol=tol)


@given(pose)
def test_compose_with_inverse_is_identity(p):
    close_pose(g.compose(p, g.inverse(p)), [0, 0, 0])
    close_pose(g.compose(g.inverse(p), p), [0, 0, 0])


@given(pose, pose, pose)
def test_composition_is_associative(a, b, c):
    close_pose(g.compose(g.compose(a, b), c), g.compose(a, g.compose(b, c)), tol=1e-5)


@given(st.lists(small_inc, min_size=1, max_size=8), pose)
@settings(max_examples=60)
def test_increments_waypoints_round_trip(incs, anchor):
    inc = np.stack(incs)
    inc[:, 2] = g.wrap_angle(inc[:, 2])
    wp = g.waypoints_from_increments(inc, anchor)
    close_pose(g.increments_from_waypoints(wp, anchor), inc, tol=1e-6)


@given(pose, st.tuples(coord, coord).map(np.array))
def test_world_body_points_round_trip(p, pt):
    body = g.world_to_body_points(p, pt)
    assert np.allclose(g.body_to_world_points(p, body), pt, atol=1e-6)


def test_rep103_frames():
    # A vessel at the origin facing +y (yaw 90 deg): a point at world +y is ahead, world -x is to its left.
    p = np.array([0.0, 0.0, math.pi / 2])
    assert np.allclose(g.world_to_body_points(p, [0.0, 5.0]), [5.0, 0.0])
    assert np.allclose(g.world_to_body_points(p, [-2.0, 0.0]), [0.0, 2.0])
    # Driving 1 m forward then turning left by 90 deg, three times, traces a square counter-clockwise.
    inc = np.array([[1.0, 0.0, math.pi / 2]] * 4)
    wp = g.waypoints_from_increments(inc)
    assert np.allclose(wp[:, :2], [[1, 0], [1, 1], [0, 1], [0, 0]], atol=1e-12)


def test_wrap_angle_range_and_scalars():
    a = np.linspace(-30, 30, 1001)
    w = g.wrap_angle(a)
    assert np.all(w >= -math.pi) and np.all(w < math.pi)
    assert np.allclose(np.sin(w), np.sin(a)) and np.allclose(np.cos(w), np.cos(a))
    assert isinstance(g.wrap_angle(7.0), float)
    assert g.angle_diff(0.1, 2 * math.pi - 0.1) == pytest.approx(0.2)


def test_increments_from_poses_and_path_length():
    poses = np.array([[0, 0, 0], [1, 0, 0], [1, 1, math.pi / 2]])
    inc = g.increments_from_poses(poses)
    assert np.allclose(inc[0], [1, 0, 0])
    assert np.allclose(inc[1], [0, 1, math.pi / 2])
    assert g.path_length(poses) == pytest.approx(2.0)


def test_bad_shapes_raise():
    with pytest.raises(ValueError):
        g.compose([1, 2], [0, 0, 0])
    with pytest.raises(ValueError):
        g.waypoints_from_increments(np.zeros(3))


def test_pose2_dataclass():
    a = g.Pose2(1.0, 2.0, 0.5)
    b = a.compose(a.inverse())
    assert abs(b.x) < 1e-12 and abs(b.y) < 1e-12 and abs(b.yaw) < 1e-12


def test_accumulate_increments_matches_for_numpy_and_torch():
    import torch

    inc = np.array([[[1.0, 0.1, 0.2], [0.9, -0.2, -0.1], [1.1, 0.0, 0.3]]])
    ref = g.waypoints_from_increments(inc[0])
    assert np.allclose(g.accumulate_increments(inc)[0], ref)
    t = g.accumulate_increments(torch.tensor(inc), torch)
    assert np.allclose(t.numpy()[0], ref)
