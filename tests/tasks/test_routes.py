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


def test_a_bare_stop_is_labelled_at_the_middle_of_its_span():
    """The sampler draws a bare stop uniformly in a 20 m span; the training labels aim at the span's
    middle, which every drawn point's terminal zone contains, and the reference is cut or run on to it."""
    from rivervln.tasks.route import STOP_AFTER_TOLERANCE, route_path
    from rivervln.tasks.sampling import bare_stop_centre, bare_stop_reference, bare_stop_span

    found = []
    for index in range(40):
        world, route, run = find_route("l-turn", index=index)
        if route.terminal.kind == "stop":
            found.append((world, route, run))
        if len(found) == 3:
            break
    assert found, "no bare stop among 40 seeded l-turn routes"
    for world, route, run in found:
        path = route_path(world, route.leaf)
        lo, hi = bare_stop_span(path.length, route.subgoals[-1])
        centre = bare_stop_centre(route, path.length)
        assert lo <= route.terminal.s <= hi and centre == pytest.approx((lo + hi) / 2)
        assert abs(centre - route.terminal.s) <= STOP_AFTER_TOLERANCE
        ref = bare_stop_reference(run.path, world, route)
        geo = RouteGeometry(world, route)
        assert geo.along(ref[-1]) == pytest.approx(centre, abs=0.5) and geo.in_terminal_zone(ref[-1])
        steps = np.hypot(*np.diff(ref, axis=0).T)
        assert steps.max() < 3.0, "no jump where the reference is cut or run on"
    other = next(r for r in (find_route("bridge", index=i) for i in range(40)) if r[1].terminal.kind != "stop")
    assert np.array_equal(bare_stop_reference(other[2].path, other[0], other[1]),
                          np.asarray(other[2].path)[:, :2])
