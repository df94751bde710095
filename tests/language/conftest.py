import numpy as np
import pytest

from rivervln.tasks import TASK_FAMILIES, sample_route
from rivervln.tasks.instructions import make_instructions
from rivervln.world import sample_world


@pytest.fixture(scope="session")
def routes_for_language():
    """Instructions of both lexicons for routes of every family on a few worlds (no driving needed)."""
    plans = []
    for seed in range(6):
        world = sample_world(seed)
        for t, task in enumerate(TASK_FAMILIES):
            rng = np.random.default_rng([seed, t])
            route = sample_route(world, task, rng)
            if route is None:
                continue
            for lexicon in ("train", "test-unseen"):
                plans += make_instructions(world, route, 4, rng, lexicon=lexicon)
    assert len(plans) > 100
    return plans


