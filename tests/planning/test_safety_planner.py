import numpy as np
import pytest

from rivervln.planning import PlannerConfig, SafetyPlanner


def _free_path(planner, pts):
    return all(planner.segment_free(a, b) for a, b in zip(pts[:-1], pts[1:], strict=True))


def test_straight_free_corridor_is_kept(bridge_world):
    world, _ = bridge_world
    planner = SafetyPlanner(world)
    branch = world.branch(0)
    start = branch.point_at(10.0, 0.0)
    corridor = np.array([branch.point_at(10.0 + k, 0.0) for k in range(1, 7)])
    plan = planner.plan(start, corridor)
    assert plan.found and not plan.goal_moved
    assert np.allclose(plan.points[-1], corridor[2]) and len(plan.points) == 2


def test_path_through_a_pier_goes_around_it(bridge_world):
    world, bridge = bridge_world
    planner = SafetyPlanner(world)
    branch = world.branch(bridge.branch)
    pier_d = bridge.geometry["piers"][0][0]
    start = branch.point_at(bridge.s - 7.0, pier_d)
    corridor = np.array([branch.point_at(bridge.s - 7.0 + 2.5 * k, pier_d) for k in range(1, 7)])
    assert not planner.segment_free(start, corridor[2]) or not planner.is_free(corridor[2:3])[0]
    plan = planner.plan(start, corridor)
    assert plan.found and _free_path(planner, plan.points)
    clear = world.clearance(plan.points[1:])
    assert clear.min() >= planner.inflation - planner.config.resolution, "the hull stays clear of the pier"


def test_goal_on_land_moves_to_the_nearest_free_corridor_point(bridge_world):
    world, _ = bridge_world
    planner = SafetyPlanner(world)
    branch = world.branch(0)
    start = branch.point_at(20.0, 0.0)
    half = branch.width_at(20.0) / 2
    offsets = [half * 0.3, half * 0.6, half + 4.0, half + 5.0, half + 6.0, half + 7.0]
    corridor = np.array([branch.point_at(20.0, d) for d in offsets])
    plan = planner.plan(start, corridor)
    assert not world.in_water(corridor[2:3])[0]
    assert plan.goal_moved and plan.found
    assert planner.is_free(plan.points[-1:])[0] and world.clearance(plan.points[-1:])[0] > planner.half_beam


def test_config_is_strict():
    with pytest.raises(Exception, match="unknown"):
        PlannerConfig.from_dict({"resolution": 0.5, "inflate_everything": True})


def test_a_stop_keeps_the_bow_clear(bridge_world):
    world, _ = bridge_world
    planner = SafetyPlanner(world)
    branch = world.branch(0)
    half = branch.width_at(20.0) / 2
    path = np.array([branch.point_at(20.0, d) for d in np.linspace(0.0, half + 3.0, 12)])
    short = planner.stop_short(path)
    assert planner.can_stop_at(short[-1:])[0]
    assert world.clearance(short[-1:])[0] >= planner.inflation + planner.config.stop_clearance - 0.5
    assert np.allclose(short[0], path[0]) and len(short) < len(path)
