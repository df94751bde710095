import pytest
from route_search import find_route

from rivervln.tasks import TASK_FAMILIES


@pytest.fixture(scope="session")
def routes():
    return {task: find_route(task) for task in TASK_FAMILIES}
