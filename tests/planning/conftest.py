import pytest

from rivervln.world import sample_world


@pytest.fixture(scope="module")
def bridge_world():
    """An urban world (seed 3) and its first bridge."""
    world = sample_world(3, family="urban")
    bridges = world.objects_of("bridge")
    assert bridges, "seed 3 has a bridge"
    return world, bridges[0]
