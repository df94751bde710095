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
