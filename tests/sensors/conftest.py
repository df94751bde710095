import pytest

from rivervln.sensors import CameraModel, Renderer


@pytest.fixture(scope="module")
def renderer():
    r = Renderer(CameraModel.network())
    yield r
    r.close()
