import numpy as np
import pytest

from rivervln.data import RouteSpec
from rivervln.data.episode import sample_episode
from rivervln.tasks.progress import StageTracker
from rivervln.tasks.route import RouteGeometry


@pytest.fixture(scope="module")
def left_route():
    return sample_episode(RouteSpec(0, "val", 2, "left", ("urban", "rural"), "train"))


@pytest.fixture(scope="module")
def turn_route():
    return sample_episode(RouteSpec(0, "val", 4, "l-turn", ("urban", "rural"), "train"))


def _track(world, route, points):
    tracker = StageTracker(world, route)
    for p in points:
        tracker.update(p)
    return tracker


def test_expert_completes_its_stages(left_route, turn_route):
    for world, route, run in (left_route, turn_route):
        tracker = _track(world, route, run.trajectory.poses[::5, :2])
        assert tracker.all_done and not tracker.wrong_passage, [vars(s) for s in tracker.stages]


def test_another_opening_is_a_wrong_passage(left_route):
    world, route, _ = left_route
    goal = route.subgoals[0]
    target = world.object(goal.target_id)
    others = [o for o in world.children(target.parent) if o.category == "bridge_opening" and o.id != target.id]
    path = RouteGeometry(world, route).path
    s = np.arange(goal.s - 20.0, goal.s + 20.0, 0.5)
    tracker = _track(world, route, path.point_at(s, np.full(len(s), others[0].d)))
    assert tracker.wrong_passage and tracker.completed == 0
    assert "instead of" in tracker.stages[0].detail


def test_the_other_branch_is_a_wrong_passage(turn_route):
    world, route, _ = turn_route
    goal = route.subgoals[0]
    child = world.lineage(route.leaf)[1]
    sibling = next(b for b in world.branches if b.parent == world.branch(child).parent and b.id != child)
    pts = np.concatenate([world.branch(world.lineage(route.leaf)[0]).points[-30:], sibling.points[:40]])
    tracker = _track(world, route, pts)
    assert goal.kind == "turn" and tracker.stages[0].status == "wrong"


@pytest.fixture(scope="module")
def fork_routes():
    """Every route with a turn on the paper-scale Val and Test-Unseen splits (dataset seed 0)."""
    from rivervln.data import plan_routes

    specs = [s for s in plan_routes("paper", 0) if s.split != "train" and s.task in ("long", "l-turn", "r-turn")]
    return [(s.route_id, *sample_episode(s)) for s in specs]


def test_every_fork_is_scored_right_and_a_wrong_branch_wrong(fork_routes):
    assert len(fork_routes) >= 20
    for rid, world, route, run in fork_routes:
        i = next(k for k, g in enumerate(route.subgoals) if g.kind == "turn")
        expert = _track(world, route, run.trajectory.poses[::4, :2])
        assert expert.stages[i].status == "done", (rid, vars(expert.stages[i]))
        child = world.branch(world.lineage(route.leaf)[1])
        sibling = next(b for b in world.branches if b.parent == child.parent and b.id != child.id)
        parent = world.branch(child.parent)
        wrong = np.concatenate([parent.points[-40:], sibling.points])
        tracker = _track(world, route, wrong)
        assert tracker.stages[i].status == "wrong", (rid, vars(tracker.stages[i]))
        assert str(sibling.id) in tracker.stages[i].detail


def test_a_branch_is_scored_where_the_track_ends_up(turn_route):
    world, route, _ = turn_route
    child = world.branch(world.lineage(route.leaf)[1])
    sibling = next(b for b in world.branches if b.parent == child.parent and b.id != child.id)
    parent = world.branch(child.parent)
    # down the instructed branch, then back up and down the other one (a U-turn into the wrong channel)
    pts = np.concatenate([parent.points[-40:], child.points[:40], child.points[:40][::-1], sibling.points[:60]])
    tracker = _track(world, route, pts)
    assert tracker.stages[0].status == "wrong"
    # ... and the other way round: down the wrong branch, back, then down the instructed one
    pts = np.concatenate([parent.points[-40:], sibling.points[:40], sibling.points[:40][::-1], child.points[:60]])
    tracker = _track(world, route, pts)
    assert tracker.stages[0].status == "done" and tracker.stages[0].wrong_entered and tracker.wrong_passage
