"""A deterministic search for a driven route of each task family (shared by the task tests)."""

from rivervln.data.episode import RouteSpec, sample_episode
from rivervln.world import FAMILIES


def find_route(task, index=0):
    """(world, route, expert run) of ``task``: the dataset's own seeded sampler, any family."""
    return sample_episode(RouteSpec(0, "train", index, task, tuple(FAMILIES), "train"))
