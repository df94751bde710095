import numpy as np
import pytest

from rivervln.geometry import accumulate_increments, body_to_world_points
from rivervln.tasks.intent import AHEAD_WINDOW, REJOIN_SLOPE, ReferenceIntent

LINE = np.column_stack([np.linspace(0, 50, 51), np.zeros(51)])


def _world(intent, pose, s=None):
    inc, s = intent.increments(pose, s)
    return body_to_world_points(pose, accumulate_increments(inc[None], np)[0][:, :2]), s


def test_on_the_reference_the_intent_is_the_next_six_metres():
    wp, s = _world(ReferenceIntent(LINE), np.array([10.0, 0.0, 0.0]))
    assert s == pytest.approx(10.0) and np.allclose(wp, np.column_stack([np.arange(11, 17), np.zeros(6)]))


def test_off_the_reference_it_rejoins_at_the_slope():
    wp, _ = _world(ReferenceIntent(LINE), np.array([10.0, 2.0, 0.4]))
    assert np.allclose(wp[:, 0], np.arange(11, 17))
    assert np.allclose(wp[:, 1], np.maximum(2.0 - REJOIN_SLOPE * np.arange(1, 7), 0.0))


def test_it_ends_where_the_reference_ends_and_stays_past_it():
    intent = ReferenceIntent(LINE)
    wp, _ = _world(intent, np.array([47.0, 0.0, 0.0]))
    assert np.allclose(wp[-3:], [[50.0, 0.0]] * 3)
    pose = np.array([51.5, 0.3, 0.1])  # overshot: not sent sideways, nor back
    wp, _ = _world(intent, pose, 49.0)
    assert np.allclose(wp, np.tile(pose[:2], (6, 1)))


def test_progress_follows_its_hint_on_a_reference_that_doubles_back():
    hairpin = np.vstack([LINE, LINE[::-1] + [0.0, 6.0]])  # 50 m out, 50 m back, 6 m apart
    intent = ReferenceIntent(hairpin)
    s_out, _ = intent.project([20.0, 2.5], s_hint=18.0)
    s_back, _ = intent.project([20.0, 3.5], s_hint=84.0)
    assert s_out == pytest.approx(20.0) and s_back == pytest.approx(86.0)
    s_near, _ = intent.project([45.0, 0.0], s_hint=5.0)  # progress advances at most AHEAD_WINDOW per call
    assert s_near == pytest.approx(5.0 + AHEAD_WINDOW)
    s_far, _ = intent.project([45.0, 0.0], s_hint=500.0)  # lost: the whole reference is searched
    assert s_far == pytest.approx(45.0)
    sparse = ReferenceIntent([[0.0, 0.0], [10.0, 0.0], [100.0, 0.0]])
    assert sparse.project([50.0, 1.0], s_hint=0.0)[0] == pytest.approx(50.0), "no foot point in the window"


def test_bad_references_and_poses_are_refused():
    with pytest.raises(ValueError, match="two distinct"):
        ReferenceIntent([[0.0, 0.0]] * 3)
    with pytest.raises(ValueError, match="finite"):
        ReferenceIntent([[0.0, 0.0], [np.nan, 1.0]])
    with pytest.raises(ValueError, match="non-finite"):
        ReferenceIntent(LINE).increments([np.nan, 0.0, 0.0])
