import math

import numpy as np
import pytest
from route_search import find_route

from rivervln.tasks import TASK_FAMILIES, RouteGeometry
from rivervln.tasks.route import Route


@pytest.mark.parametrize("task", TASK_FAMILIES)
def test_every_family_yields_a_driven_route(routes, task):
    world, route, run = routes[task]
    geo = RouteGeometry(world, route)
    final = run.trajectory.final
    assert geo.terminal_satisfied(final.x, final.y, final.speed)
    assert not world.footprint_collides(run.trajectory.poses).any()
    st = run.trajectory.states
    assert np.hypot(st[:, 3], st[:, 4]).max() <= 2.0 + 0.2, "commanded <= 2.0 m/s; a little overshoot in a current"
    assert np.abs(st[:, 5]).max() <= 1.0 + 0.05
    if task == "long":
        assert len(route.subgoals) >= 2
    assert Route.from_dict(route.to_dict()) == route


def test_left_and_right_pass_through_the_named_opening(routes):
    for task in ("left", "right"):
        world, route, run = routes[task]
        goal = route.subgoals[0]
        opening = world.object(goal.target_id)
        assert opening.attributes["side"] == task
        bridge = world.object(opening.parent)
        assert bridge.attributes["count"] >= 2
        # where the hull crosses the bridge plane, it is inside the opening (pier to pier)
        geo = RouteGeometry(world, route)
        s, d = geo.path.project(run.trajectory.poses[:, :2])
        k = int(np.argmin(np.abs(s - goal.s)))
        assert abs(d[k] - opening.d) < opening.size[1] / 2 - 0.6


def test_turns_take_the_named_branch(routes):
    import shapely

    for task, side in (("l-turn", "left"), ("r-turn", "right")):
        world, route, run = routes[task]
        child = world.branch(world.lineage(route.leaf)[1])
        other = next(b for b in world.branches if b.parent == child.parent and b.id != child.id)
        assert child.side == side
        end = shapely.Point(run.trajectory.final.x, run.trajectory.final.y)
        assert child.water.contains(end) and not other.water.contains(end)


def test_terminal_conditions_are_reusable_checks(routes):
    world, route, run = routes["bridge"]
    geo = RouteGeometry(world, route)
    x, y = route.terminal.point
    assert geo.in_terminal_zone((x, y))
    assert not geo.terminal_satisfied(x, y, speed=1.0), "moving is not stopping"
    start = geo.start_pose()
    assert not geo.in_terminal_zone(start[:2])


def test_same_seed_same_route_and_trajectory():
    a, b = find_route("l-turn", index=3), find_route("l-turn", index=3)
    assert a[1] == b[1]
    assert a[2].trajectory.states.tobytes() == b[2].trajectory.states.tobytes()


def test_stop_points_keep_their_promises(routes):
    for world, route, run in routes.values():
        t = route.terminal
        geo = RouteGeometry(world, route)
        if t.kind == "stop-near-target":
            assert geo.near_distance(t.point) <= 5.0
        if t.kind == "stop-before-target":
            assert 3.0 <= t.plane_s - geo.along(t.point) <= 10.0
        assert math.isfinite(run.current_speed) and 0.0 <= run.current_speed <= 0.3
