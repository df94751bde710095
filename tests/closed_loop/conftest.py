import numpy as np
import pytest

from rivervln.closed_loop import EpisodeSpec, Scenario
from rivervln.data import RouteSpec
from rivervln.geometry import increments_from_waypoints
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


class ReferenceFollower:
    """A stand-in policy with the expert's intent: the next six 1 m waypoints of the reference path
    from the newest observation, as body-frame increments (what a perfect PGT-NAV would predict)."""

    def __init__(self, reference: np.ndarray):
        self.ref = np.asarray(reference, float)
        seg = np.hypot(*np.diff(self.ref, axis=0).T)
        self.s = np.concatenate([[0.0], np.cumsum(seg)])
        self.pose = None
        self.seen = 0

    def observe(self, rgb, pose):
        assert rgb.shape == (288, 512, 3) and rgb.dtype == np.uint8
        self.pose = np.asarray(pose, float)
        self.seen += 1

    def decide(self, phase, grounding):
        k = int(np.argmin(np.linalg.norm(self.ref - self.pose[:2], axis=1)))
        marks = np.minimum(self.s[k] + np.arange(1, 7), self.s[-1])
        pts = np.stack([np.interp(marks, self.s, self.ref[:, 0]), np.interp(marks, self.s, self.ref[:, 1])], -1)
        heads = np.arctan2(*np.diff(np.vstack([self.pose[:2], pts]), axis=0).T[::-1])
        heads = np.where(np.linalg.norm(np.diff(np.vstack([self.pose[:2], pts]), axis=0), axis=1) < 1e-6,
                         self.pose[2], heads)
        return increments_from_waypoints(np.column_stack([pts, heads]), self.pose)
