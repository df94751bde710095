import math

import numpy as np
import pytest

from rivervln.errors import ConfigError
from rivervln.vessel import Catamaran, RiverCurrent, ThrusterCommand, UniformCurrent, VesselState
from rivervln.world import sample_world


@pytest.fixture(scope="module")
def world():
    return sample_world(7, forks=0)


def test_current_profile_follows_the_channel(world):
    current = RiverCurrent(world, max_speed=0.4)
    b = world.branches[0]
    s = b.length / 2
    heading = b.pose_at(s)[2]
    mid = b.point_at(s, 0.0)
    vx, vy = current.velocity(*mid)
    assert math.hypot(vx, vy) == pytest.approx(0.4, abs=0.03)
    assert abs(math.remainder(math.atan2(vy, vx) - heading, 2 * math.pi)) < 0.1, "flows downstream"
    near_bank = b.point_at(s, 0.45 * b.width_at(s))
    assert math.hypot(*current.velocity(*near_bank)) < 0.12, "weak near the banks"
    assert current.velocity(1e6, 1e6) == (0.0, 0.0)
    with pytest.raises(ConfigError):
        RiverCurrent(world, max_speed=0.9)


def test_current_pushes_a_drifting_vessel_downstream(world):
    current = RiverCurrent(world, max_speed=0.3)
    vessel = Catamaran(current=current)
    b = world.branches[0]
    s0 = 40.0
    pose = b.pose_at(s0)
    state = VesselState.from_pose(b.point_at(s0, 0.0).tolist() + [pose[2] + 1.0])
    for _ in range(600):  # 30 s adrift
        state = vessel.step(state, ThrusterCommand(0.0, 0.0), 0.05)
    s1, _ = b.project(np.array([state.x, state.y]))
    assert s1 - s0 > 5.0


def test_uniform_current_relative_velocity():
    vessel = Catamaran(current=UniformCurrent(0.0, 0.3))
    state = VesselState()
    for _ in range(1200):
        state = vessel.step(state, ThrusterCommand(0.0, 0.0), 0.05)
    # adrift, the vessel moves with the water: world velocity ~ (0, 0.3)
    c, s = math.cos(state.yaw), math.sin(state.yaw)
    vy_world = s * state.u + c * state.v
    assert vy_world == pytest.approx(0.3, abs=0.03)
