"""A deterministic search for a driven route of each task family (shared by the task tests)."""

import numpy as np

from rivervln.tasks import TASK_FAMILIES, RouteRejected, drive_expert, sample_route
from rivervln.world import sample_world


def find_route(task, seeds=range(40)):
    """The first (world, route, expert run) of ``task`` over world seeds: a deterministic search."""
    for seed in seeds:
        world = sample_world(seed)
        for attempt in range(4):
            rng = np.random.default_rng([seed, TASK_FAMILIES.index(task), attempt])
            route = sample_route(world, task, rng)
            if route is None:
                continue
            try:
                return world, route, drive_expert(world, route, rng)
            except RouteRejected:
                continue
    raise AssertionError(f"no {task} route found")


