import pytest

from rivervln.closed_loop import EpisodeSpec, Scenario
from rivervln.data import RouteSpec
from rivervln.sensors import Renderer


@pytest.fixture(scope="session")
def renderer():
    r = Renderer()
    yield r
    r.close()


@pytest.fixture(scope="session")
def left_scenario():
    """Val route 2 of the paper-scale specs: a Left task (three-opening bridge, then a stop)."""
    return Scenario(EpisodeSpec(RouteSpec(0, "val", 2, "left", ("urban", "rural"), "train"), 0, 0))
