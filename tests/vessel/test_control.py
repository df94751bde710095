import math

import numpy as np
import pytest
import shapely

from rivervln.vessel import Catamaran, ControllerConfig, PathFollower, VesselState, simulate


@pytest.fixture(scope="module")
def vessel():
    return Catamaran()


def curvature_radius(states):
    speed = np.hypot(states[:, 3], states[:, 4])
    r = np.abs(states[:, 5])
    moving = speed > 0.5
    return speed[moving] / np.maximum(r[moving], 1e-9)


def test_follower_tracks_a_curved_path(vessel):
    xs = np.linspace(0, 120, 241)
    path = np.stack([xs, 8 * np.sin(xs / 15)], -1)
    f = PathFollower(vessel, path)
    traj = simulate(vessel, f, VesselState(), 200.0, stop=f.arrived)
    st = traj.states
    ct = shapely.distance(shapely.points(st[:, :2]), shapely.LineString(path))
    assert ct[st[:, 8] > 5].max() < 0.5
    speed = np.hypot(st[:, 3], st[:, 4])
    assert speed.max() <= 2.0 + 0.1
    assert f.arrived(traj.final)


def test_cannot_turn_tighter_than_the_limits(vessel):
    path = np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 30.0], [0.0, 30.0]])  # two right-angle corners
    f = PathFollower(vessel, path)
    traj = simulate(vessel, f, VesselState(), 200.0, stop=f.arrived)
    st = traj.states
    assert np.abs(st[:, 5]).max() <= 1.0 + 0.05
    assert curvature_radius(st).min() >= 2.0 * 0.9


def test_closed_loop_speed_limit(vessel):
    cfg = ControllerConfig(max_speed=1.5)
    path = np.array([[0.0, 0.0], [80.0, 0.0]])
    f = PathFollower(vessel, path, cfg)
    st = simulate(vessel, f, VesselState(), 120.0, stop=f.arrived).states
    assert np.hypot(st[:, 3], st[:, 4]).max() <= 1.5 + 0.08


def test_stops_at_the_end_with_reverse_thrust_and_holds(vessel):
    path = np.array([[0.0, 0.0], [60.0, 0.0]])
    f = PathFollower(vessel, path)
    traj = simulate(vessel, f, VesselState(u=1.5), 90.0)
    st = traj.states
    assert (st[:, 6] < -1.0).any() or (st[:, 7] < -1.0).any(), "decelerates with reverse thrust"
    final = traj.final
    assert math.hypot(final.x - 60.0, final.y) < 1.5
    assert final.speed < 0.15
    # and it stays there
    more = simulate(vessel, f, final, 20.0).final
    assert math.hypot(more.x - 60.0, more.y) < 1.5


def test_starting_off_the_path_converges(vessel):
    path = np.array([[0.0, 0.0], [100.0, 0.0]])
    f = PathFollower(vessel, path)
    st = simulate(vessel, f, VesselState(y=6.0, yaw=0.5), 120.0, stop=f.arrived).states
    late = st[st[:, 0] > 40.0]
    assert np.abs(late[:, 1]).max() < 0.5


def test_bad_path_raises(vessel):
    with pytest.raises(ValueError):
        PathFollower(vessel, [[0.0, 0.0]])
    with pytest.raises(ValueError):
        PathFollower(vessel, [[1.0, 1.0], [1.0, 1.0]])
