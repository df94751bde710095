import math

import numpy as np

from rivervln.geometry import path_length
from rivervln.planning import SafetyPlanner
from rivervln.planning.executor import Executor


def _inside_a_piers_inflation(world, bridge, planner):
    """A pose on a pier's line before the bridge, inside the pier's inflation but clear of the pier,
    heading down the channel (into the pier)."""
    branch = world.branch(bridge.branch)
    pier_d = bridge.geometry["piers"][0][0]
    for back in np.arange(8.0, 0.0, -0.1):
        xy = branch.point_at(bridge.s - back, pier_d)
        if not planner.is_free(xy[None])[0]:
            assert world.clearance(xy[None])[0] > planner.half_beam, "the hull's sides clear of the pier"
            return np.array([*xy, branch.pose_at(bridge.s - back)[2]])
    raise AssertionError("no point in front of the pier lies inside its inflation")


def test_a_vessel_blocked_inside_an_inflation_gets_the_planned_way_out(bridge_world):
    """Blocked inside a pier's inflation, the executor hands on the planner's path out of it (a stop at
    its end), not a 5 cm stub where the vessel is: the shield simulates that path's swing, and the stub
    is its last candidate ("halt"). A stub on every decision held the expert beside a pier, drifting,
    until the episode ended at rest (seed 1, s1_val_0035_i2_t017, the ceiling's one failure on Val)."""
    world, bridge = bridge_world
    planner = SafetyPlanner(world)
    pose = _inside_a_piers_inflation(world, bridge, planner)
    ahead = np.tile([1.0, 0.0, 0.0], (6, 1))  # straight on, into the pier
    out = Executor(planner).execute(pose[:2], pose[2], pose, ahead, odometer=30.0, speed=0.0)
    assert out.record["goal_moved"] and out.stop and not out.terminal, "a blocked stop"
    assert np.allclose(out.path[0], pose[:2])
    assert path_length(out.path) > 0.5, "a way out, not a stub"
    assert planner.is_free(out.path[-1:])[0] and planner.can_stop_at(out.path[-1:])[0]
    assert math.dist(out.path[-1], pose[:2]) > planner.config.resolution
