"""Every training frame's targets are the clean expert's intent from that frame's state (DART)."""

import numpy as np

from rivervln.data import RiverVLNDataset
from rivervln.geometry import accumulate_increments, body_to_world_points
from rivervln.tasks.intent import ReferenceIntent


def _offsets(ep, k_frames):
    intent = ReferenceIntent(ep.meta["expert"]["reference_path"])
    out, s = [], None
    for k in k_frames:
        s, d = intent.project(ep.poses[k][:2], s)
        out.append((s, d))
    return intent, out


def test_gust_frames_are_labelled_back_to_the_reference(tiny):
    ep = RiverVLNDataset(tiny).episodes("train")[0]
    assert ep.meta["source"] == {"kind": "expert", "disturbance": 1.0}
    intent, progress = _offsets(ep, range(ep.n_frames))
    off = np.array([abs(d) for _, d in progress])
    k_far = [k for k in range(ep.n_frames) if off[k] > 0.8 and progress[k][0] < intent.length - 10]
    assert k_far, "the gusts push the train route's expert off its reference"
    for k in k_far:
        w6 = body_to_world_points(ep.poses[k], accumulate_increments(ep.targets(k)[None], np)[0, -1:, :2])[0]
        s6, d6 = intent.project(w6, progress[k][0])
        assert abs(d6) < off[k] - 0.5 and s6 > progress[k][0] + 4.0, f"frame {k} is not corrected"
    future = np.stack([ep.recorded_future(k) for k in k_far])
    assert np.abs(future - ep.intent_targets[k_far]).max() > 0.1, "labels are not the disturbed future"


def test_clean_frames_follow_the_recorded_path_and_stop_at_its_end(tiny):
    ep = RiverVLNDataset(tiny).episodes("val")[0]
    mid = range(5, ep.n_frames - 10)
    diff = [np.linalg.norm(accumulate_increments(ep.targets(k)[None], np)[0, -1, :2]
                           - accumulate_increments(ep.recorded_future(k)[None], np)[0, -1, :2]) for k in mid]
    assert np.mean(diff) < 0.3, "without gusts the intent is what the expert did"
    last = ep.targets(ep.n_frames - 1)
    assert np.hypot(*last[:, :2].T).sum() < 1.0 and np.abs(last[1:, :2]).max() < 1e-3, \
        "at the stop the intent is to reach the reference's end (within the stop's tolerance) and stay"
    lengths = [np.hypot(*ep.targets(k)[:, :2].T).sum() for k in range(ep.n_frames - 8, ep.n_frames)]
    assert lengths[0] > 4.0 and lengths[-1] < 1.0 and lengths[-4] < lengths[0], "the plan shortens into the stop"


def test_phase_ages_count_frames_since_the_true_phase_began(tiny):
    ep = RiverVLNDataset(tiny).episodes("val")[0]
    idx, ages = np.asarray(ep.frames["phase_index"]), ep.phase_ages
    starts = np.flatnonzero(np.r_[True, idx[1:] != idx[:-1]])
    assert len(starts) >= 2 and (ages[starts] == 0).all()
    for a, b in zip(starts, np.r_[starts[1:], len(idx)], strict=True):
        assert (ages[a:b] == np.arange(b - a)).all()
