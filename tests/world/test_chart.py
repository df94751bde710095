import math

import numpy as np
import pytest

from rivervln.world import sample_world
from rivervln.world.chart import ForkChart


@pytest.fixture(scope="module")
def world():
    return sample_world(4)


def test_fork_ahead_is_the_rest_of_the_forking_branch(world):
    parents = {b.parent for b in world.branches if b.parent is not None}
    assert parents, "this world has a fork"
    chart = ForkChart(world)
    trunk = world.branch(world.lineage(world.leaves()[0])[0])
    assert trunk.id in parents
    for s in (5.0, trunk.length / 2, trunk.length - 3.0):
        for d in (0.0, trunk.width_at(s) / 4):
            assert chart.fork_ahead(trunk.point_at(s, d)) == pytest.approx(trunk.length - s, abs=0.6)
    along = [chart.fork_ahead(trunk.point_at(s, 0.0)) for s in np.linspace(1.0, trunk.length - 1.0, 30)]
    assert all(a > b for a, b in zip(along, along[1:], strict=False)), "it shrinks as the vessel nears the fork"


def test_no_fork_ahead_on_a_branch_that_ends_the_network(world):
    chart = ForkChart(world)
    leaf = world.branch(world.leaves()[0])
    assert math.isinf(chart.fork_ahead(leaf.point_at(leaf.length / 2, 0.0)))
    with pytest.raises(ValueError, match="finite"):
        chart.fork_ahead((math.nan, 0.0))


def test_channel_metres_run_on_across_a_junction_as_a_route_does(world):
    from rivervln.tasks.route import route_path

    chart = ForkChart(world)
    leaf = world.leaves()[0]
    path = route_path(world, leaf)
    for s in np.linspace(2.0, path.length - 2.0, 25):
        fork, d, along = chart.locate(path.point_at(s, 0.0))
        assert along == pytest.approx(s, abs=0.6) and abs(d) < 0.6
    trunk = world.branch(world.lineage(leaf)[0])
    end = chart.down_channel(trunk.point_at(trunk.length - 20.0, 0.0), 50.0)
    assert math.dist(end, trunk.point_at(trunk.length, 0.0)) < 0.6, "it stops at the junction it cannot choose"


def test_a_bank_point_is_on_the_bank_nearest_the_landmark(world):
    chart = ForkChart(world)
    trunk = world.branch(world.lineage(world.leaves()[0])[0])
    a, b = (br for br in world.branches if br.parent == trunk.id)
    s = min(a.length, b.length) / 2
    landmark = b.point_at(s, b.width_at(s) / 2 + 3.0)  # on land, 3 m beyond b's left bank
    point = chart.bank_point(landmark)
    assert math.dist(point, b.point_at(s, b.width_at(s) / 2)) < 1.0, "b's bank, beside the landmark"
    assert chart.bank_point(b.point_at(s, 0.0)) is None, "a point in the water has none"
def test_the_point_beside_a_target_in_the_water_is_abreast_of_it_toward_the_centreline(world):
    chart = ForkChart(world)
    trunk = world.branch(world.lineage(world.leaves()[0])[0])
    for target_d, want in ((4.0, 0.5), (-6.0, -2.5), (1.0, -2.5)):
        s, d = (float(v) for v in trunk.project(chart.beside(trunk.point_at(60.0, target_d), 3.5)))
        assert s == pytest.approx(60.0, abs=0.6) and d == pytest.approx(want, abs=0.3)
