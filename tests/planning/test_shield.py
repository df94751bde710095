import math

import numpy as np
import pytest

from rivervln.planning import Shield, ShieldConfig
from rivervln.vessel import Catamaran, ControllerConfig, PathFollower, UniformCurrent, VesselState


def _state_before_pier(world, bridge, gap: float, speed: float) -> VesselState:
    branch = world.branch(bridge.branch)
    pier_d = bridge.geometry["piers"][0][0]
    x, y, yaw = branch.pose_at(bridge.s - gap)
    at = branch.point_at(bridge.s - gap, pier_d)
    return VesselState.from_pose((at[0], at[1], yaw), u=speed)


def _simulate(world, follower, vessel, state, seconds: float) -> bool:
    """Whether the hull touches anything within ``seconds`` of following ``follower``'s path."""
    s = state
    for _ in range(int(round(seconds / follower.config.dt))):
        s = vessel.step(s, follower.command(s), follower.config.dt)
        if world.map.footprint_collides(np.array([s.pose]))[0]:
            return True
    return False


def test_decisions_that_keep_aiming_into_a_pier_never_touch_it(bridge_world):
    world, bridge = bridge_world
    state = _state_before_pier(world, bridge, gap=9.0, speed=1.5)
    heading = np.array([math.cos(state.yaw), math.sin(state.yaw)])
    vessel = Catamaran(current=UniformCurrent(0.1, -0.1))
    control = ControllerConfig(max_speed=1.5)

    def into_pier(s):
        here = np.array([s.x, s.y])
        return np.vstack([here, here + 12.0 * heading])  # straight through the pier, every decision

    unchecked = PathFollower(vessel, into_pier(state), control, stop_at_end=False)
    assert _simulate(world, unchecked, vessel, state, 10.0), "the test's path does run into the pier"

    shield, follower, s, choices = Shield(world), PathFollower(vessel, into_pier(state), control), state, []
    for _ in range(10):  # 20 s of decisions
        go = shield.guard(follower, vessel, s, into_pier(s), False, 2.0)
        choices.append(go.choice)
        follower.retarget(go.path, stop_at_end=go.stop, speed=go.speed)
        for _ in range(40):
            s = vessel.step(s, follower.command(s), control.dt)
            assert not world.map.footprint_collides(np.array([s.pose]))[0], f"contact after {choices}"
    assert choices[0] == "as planned" and set(choices[1:]) - {"as planned"}, choices


def test_far_from_everything_nothing_changes(bridge_world):
    world, bridge = bridge_world
    branch = world.branch(0)
    x, y, yaw = branch.pose_at(20.0)
    clear = float(world.clearance(np.array([[x, y]]))[0])
    state = VesselState.from_pose((x, y, yaw), u=0.5)
    path = np.vstack([[x, y], [x + 3 * math.cos(yaw), y + 3 * math.sin(yaw)]])
    vessel = Catamaran()
    follower = PathFollower(vessel, path, ControllerConfig(max_speed=0.5))
    shield = Shield(world, ShieldConfig(horizon=1.0))
    assert clear - shield.watch.radius > shield._reach(0.5, 0.0, 1.0), "mid-channel at seed 3, 20 m in"
    go = shield.guard(follower, vessel, state, path, True, 1.0)
    assert go.choice == "as planned" and go.record is None and go.speed is None
    assert np.array_equal(go.path, path) and go.stop


def test_a_follower_copy_leaves_the_original_untouched():
    vessel = Catamaran()
    follower = PathFollower(vessel, [[0.0, 0.0], [10.0, 0.0]], ControllerConfig(max_speed=1.5))
    twin = follower.copy()
    twin.retarget([[0.0, 0.0], [0.0, 10.0]], stop_at_end=False, speed=0.3)
    s = VesselState.from_pose((0.0, 0.0, 0.0), u=1.0)
    for _ in range(40):
        s = vessel.step(s, twin.command(s), 0.05)
    assert follower.points == [[0.0, 0.0], [10.0, 0.0]] and follower.speed == 1.5
    assert follower.loops is not twin.loops and follower.loops._iu == 0.0
    assert twin.speed == 0.3


def test_config_is_strict():
    with pytest.raises(Exception, match="unknown"):
        ShieldConfig.from_dict({"horizon": 4.0, "never_collide": True})
