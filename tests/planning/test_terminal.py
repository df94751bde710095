"""The terminal maneuver's stop point: from a target's fix on the chart, from a bare stop's expected
distance, from the prediction; a point not from a fix only moves nearer."""

import math

import numpy as np
import pytest

from rivervln.planning import SafetyPlanner
from rivervln.planning.executor import Executor
from rivervln.planning.terminal import NO_STOP, StopGoal, TerminalIntent
from rivervln.tasks.plan import Phase
from rivervln.tasks.route import STOP_NEAR_RADIUS
from rivervln.world import sample_world
from rivervln.world.chart import ForkChart


@pytest.fixture(scope="module")
def world():
    return sample_world(3, family="urban")


@pytest.fixture(scope="module")
def planner(world):
    return SafetyPlanner(world)


def _pose(branch, s, d=0.0):
    return branch.pose_at(s) + np.array([*(branch.point_at(s, d) - branch.point_at(s, 0.0)), 0.0])


def _straight(pose, length, step=1.0):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.array([pose[:2] + k * step * np.array([c, s]) for k in range(int(length / step) + 1)])


def test_a_bank_landmark_fix_gives_the_stoppable_point_beside_it(world, planner):
    branch = world.branch(0)
    pose = _pose(branch, 20.0)
    half = branch.width_at(45.0) / 2
    bank = branch.point_at(45.0, half)  # the zone's anchor: the bank point beside a landmark on the left
    landmark = branch.point_at(45.0, half + 8.0)  # the fix: the landmark itself, on land
    goal = StopGoal(planner, 0.5).update(TerminalIntent(Phase.STOP_NEAR, tuple(landmark)), pose, 1.5,
                                         _straight(pose, 6.0), resting=False)
    assert goal is not None and planner.can_stop_at(goal[None])[0]
    assert math.dist(goal, bank) <= STOP_NEAR_RADIUS - 1.5, "well inside the 5 m zone"
    assert math.dist(goal, bank) >= planner.inflation, "not on the bank"


def test_a_fix_goal_stays_ahead_of_the_braking_distance(world, planner):
    branch = world.branch(0)
    pose = _pose(branch, 30.0)
    behind = branch.point_at(26.0, branch.width_at(26.0) / 2 + 5.0)
    goal = StopGoal(planner, 0.5).update(TerminalIntent(Phase.STOP_NEAR, tuple(behind)), pose, 1.5,
                                         _straight(pose, 6.0), resting=False)
    forward = (goal - pose[:2]) @ np.array([math.cos(pose[2]), math.sin(pose[2])])
    assert forward >= 1.5 ** 2 / (2 * 0.5), "no goal the vessel would have to turn back for"


def test_stop_before_target_stops_short_of_its_plane(world, planner):
    branch = world.branch(0)
    chart = ForkChart(world)
    pose = _pose(branch, 20.0, 1.0)
    target = branch.point_at(50.0, 0.0)
    goal = StopGoal(planner, 0.5, chart).update(TerminalIntent(Phase.STOP_BEFORE, tuple(target)), pose,
                                                1.0, _straight(pose, 6.0), resting=False)
    s, _ = branch.project(goal[None])
    assert 3.0 <= 50.0 - float(s[0]) <= 10.0, "inside the stop-before zone"


def test_a_bare_stop_waits_until_its_distance_is_within_reach(world, planner):
    branch = world.branch(0)
    pose = _pose(branch, 20.0)
    path = _straight(pose, 6.0)
    goal = StopGoal(planner, 0.5)
    assert goal.update(TerminalIntent(Phase.STOP, stop_in=15.0), pose, 1.5, path, resting=True) is None
    point = goal.update(TerminalIntent(Phase.STOP, stop_in=4.0), pose, 1.5, path, resting=False)
    assert point is not None and math.dist(point, pose[:2]) == pytest.approx(4.0, abs=1e-6)
    assert goal.source == "distance"


def test_a_bare_stop_on_a_chart_is_its_distance_down_the_channel_from_the_start(world, planner):
    branch = world.branch(0)
    pose = _pose(branch, 35.0, 3.0)  # past this world's bridge (s = 46 m): open water at s = 60 m
    goal = StopGoal(planner, 0.5, ForkChart(world))
    point = goal.update(TerminalIntent(Phase.STOP, stop_in=25.0), pose, 1.5, _straight(pose, 6.0), resting=False)
    assert goal.source == "channel" and point is not None, "far beyond the prediction's reach: set at once"
    s, d = branch.project(point[None])
    assert float(s[0]) == pytest.approx(60.0, abs=1.0) and float(d[0]) == pytest.approx(3.0, abs=1.0), \
        "on the vessel's own line"
    later = _pose(branch, 50.0, 3.0)
    again = goal.update(TerminalIntent(Phase.STOP, stop_in=10.0), later, 1.5, _straight(later, 6.0), resting=True)
    assert math.dist(again, point) <= 1.5, "the same point as the estimate runs down"


def test_a_prediction_stop_point_only_moves_nearer(world, planner):
    branch = world.branch(0)
    pose = _pose(branch, 20.0)
    goal = StopGoal(planner, 0.5)
    intent = TerminalIntent(Phase.STOP)
    assert goal.update(intent, pose, 1.5, _straight(pose, 6.0), resting=False) is None, "not yet at rest"
    first = goal.update(intent, pose, 1.0, _straight(pose, 3.0), resting=True)
    assert math.dist(first, pose[:2]) == pytest.approx(3.0)
    later = goal.update(intent, pose, 1.0, _straight(pose, 6.0), resting=True)
    assert np.allclose(later, first), "a longer prediction does not run the stop point ahead"
    nearer = goal.update(intent, pose, 1.0, _straight(pose, 2.0), resting=True)
    assert math.dist(nearer, pose[:2]) == pytest.approx(2.0)


def test_executor_brings_a_fix_goal_into_its_path(world, planner):
    branch = world.branch(0)
    pose = _pose(branch, 20.0)
    half = branch.width_at(28.0) / 2
    landmark = branch.point_at(28.0, half + 6.0)
    ex = Executor(planner, decel=0.5, chart=ForkChart(world))
    straight = np.tile([1.0, 0.0, 0.0], (6, 1))
    out = ex.execute(pose[:2], pose[2], pose, straight, TerminalIntent(Phase.STOP_NEAR, tuple(landmark)), 30.0, 1.0)
    assert out.stop and out.terminal and out.record["terminal"]["source"] == "fix"
    assert np.allclose(out.path[-1], out.record["terminal"]["goal"], atol=1e-3)
    assert math.dist(out.path[-1], branch.point_at(28.0, half)) <= STOP_NEAR_RADIUS
    plain = Executor(planner).execute(pose[:2], pose[2], pose, straight, NO_STOP, 30.0, 1.0)
    assert not plain.stop and not plain.terminal and "terminal" not in plain.record


def test_the_nearest_point_of_a_one_point_path_is_that_point():
    """A stop-shortened path can shrink to a single point (no room to stop ahead)."""
    from rivervln.planning.executor import _nearest_on

    point, s = _nearest_on(np.array([[1.0, 2.0]]), np.array([0.0, 0.0]))
    assert np.allclose(point, [1.0, 2.0]) and s == 0.0
    point, s = _nearest_on(np.array([[0.0, 0.0], [4.0, 0.0]]), np.array([1.0, 3.0]))
    assert np.allclose(point, [1.0, 0.0]) and s == pytest.approx(1.0)


def test_a_target_in_the_water_gets_a_goal_abreast_of_it_not_in_line_with_it(world, planner):
    branch = world.branch(0)
    pose = _pose(branch, 20.0)
    target = branch.point_at(45.0, 0.0)  # a moored boat dead ahead: the current would set the hull onto it
    goal = StopGoal(planner, 0.5, ForkChart(world)).update(
        TerminalIntent(Phase.STOP_NEAR, tuple(target), in_water=True), pose, 1.5, _straight(pose, 6.0), resting=False)
    s, d = (float(v) for v in branch.project(goal))
    assert abs(s - 45.0) < 1.5 and abs(d) > 2.5, "beside it, at its station"
    assert math.dist(goal, target) < STOP_NEAR_RADIUS


def test_a_bank_landmarks_fix_that_fell_in_the_water_is_not_moved_across_the_channel(world, planner):
    branch = world.branch(0)
    pose = _pose(branch, 20.0)
    half = branch.width_at(45.0) / 2
    fix = branch.point_at(45.0, half - 2.0)  # a building's fix, erring 2 m into the water
    goal = StopGoal(planner, 0.5, ForkChart(world)).update(
        TerminalIntent(Phase.STOP_NEAR, tuple(fix)), pose, 1.5, _straight(pose, 6.0), resting=False)
    assert math.dist(goal, fix) < 1.5, "the point nearest the fix, by the bank"


def test_a_final_stop_across_the_channel_is_held_on_the_channels_heading():
    from rivervln.planning.executor import HOLD_ACROSS, final_hold_yaw

    channel = -1.11
    assert final_hold_yaw(channel + 0.5 * HOLD_ACROSS, channel) == pytest.approx(channel + 0.5 * HOLD_ACROSS)
    assert final_hold_yaw(-1.8, channel) == pytest.approx(channel), "40° across the current: turn onto the channel"
    assert final_hold_yaw(math.pi - 0.05, -math.pi + 0.05) == pytest.approx(math.pi - 0.05), "6° off, across ±pi"
    upstream = channel + math.pi
    assert final_hold_yaw(2.49, -0.24) == pytest.approx(math.remainder(-0.24 + math.pi, 2 * math.pi)), \
        "bow upstream, 24° off the axis: onto the upstream heading, not a 157° turn"
    assert final_hold_yaw(upstream - 0.05, channel) == pytest.approx(upstream - 0.05), "along the axis, bow upstream"
