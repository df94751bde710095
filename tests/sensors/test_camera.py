import math

import numpy as np
import pytest

from rivervln.errors import ConfigError
from rivervln.sensors import CameraModel, CameraMount


def test_paper_field_of_view():
    for cam in (CameraModel.native(), CameraModel.network()):
        assert cam.hfov_deg == pytest.approx(91.5, abs=0.1)
        assert cam.vfov_deg == 60.0
    assert (CameraModel.native().width, CameraModel.native().height) == (1280, 720)


def test_projection_of_known_points():
    cam = CameraModel.network(CameraMount(x=0.0, z=1.2))
    pose = (10.0, 5.0, math.pi / 2)  # facing +y
    ahead = np.array([10.0, 25.0, 1.2])  # 20 m straight ahead at camera height
    px, depth = cam.project(pose, ahead)
    assert np.allclose(px, [256.0, 144.0]) and depth == pytest.approx(20.0)
    top = np.array([10.0, 25.0, 1.2 + 20 * math.tan(math.radians(30))])  # on the upper edge of the view
    assert cam.project(pose, top)[0][1] == pytest.approx(0.0, abs=1e-9)
    left = np.array([9.0, 25.0, 1.2])  # facing +y, world -x is to the left
    assert cam.project(pose, left)[0][0] < 256.0


def test_back_projection_round_trip():
    cam = CameraModel.native(CameraMount(x=0.5, y=0.1, z=1.3, pitch=0.05))
    rng = np.random.default_rng(0)
    pts = np.stack([rng.uniform(5, 80, 50), rng.uniform(-30, 30, 50), rng.uniform(-1, 10, 50)], -1)
    pose = (1.0, -2.0, 0.4)
    px, depth = cam.project(pose, pts)
    assert np.allclose(cam.back_project(pose, px, depth), pts, atol=1e-6)


def test_ray_to_water_and_horizon():
    cam = CameraModel.network()
    pose = (0.0, 0.0, 0.0)
    hit = cam.ray_to_water(pose, np.array([256.0, 200.0]))
    assert hit[2] == pytest.approx(0.0, abs=1e-9) and hit[0] > 0
    assert np.isnan(cam.ray_to_water(pose, np.array([256.0, 100.0]))).all(), "above the horizon"


def test_gl_matrices_agree_with_projection():
    cam = CameraModel(320, 180, 60.0, CameraMount(pitch=0.1))
    pose = (3.0, 4.0, -0.7)
    pts = np.array([[20.0, -10.0, 2.0], [30.0, -20.0, 0.0], [10.0, -8.0, 5.0]])
    clip = (cam.projection_matrix().astype(float) @ cam.view_matrix(pose).astype(float)
            @ np.c_[pts, np.ones(3)].T).T
    ndc = clip[:, :2] / clip[:, 3:4]
    gl_px = np.stack([(ndc[:, 0] + 1) / 2 * cam.width, (1 - ndc[:, 1]) / 2 * cam.height], -1)
    assert np.allclose(gl_px, cam.project(pose, pts)[0], atol=1e-3)


def test_bad_sizes():
    with pytest.raises(ConfigError):
        CameraModel.from_size("big")
    with pytest.raises(ConfigError):
        CameraModel(4, 4)
    assert CameraModel.from_size("1280x720").width == 1280
