import dataclasses

import numpy as np

from rivervln.data import plan_routes
from rivervln.data.builder import TRAIN_DISTURBANCE
from rivervln.data.episode import sample_episode


def _deviation(run) -> float:
    dense = np.concatenate([np.linspace(a, b, 5, endpoint=False) for a, b in zip(run.path[:-1], run.path[1:],
                                                                                  strict=True)])
    return max(np.min(np.linalg.norm(dense - q[:2], axis=1)) for q in run.trajectory.poses[::10])


def test_train_demonstrations_swing_off_and_recover():
    specs = plan_routes("tiny")
    assert {s.disturbance for s in specs if s.split == "train"} == {TRAIN_DISTURBANCE}
    assert {s.disturbance for s in specs if s.split != "train"} == {0.0}
    spec = next(s for s in plan_routes("paper") if s.split == "train" and s.task == "left")
    _, _, noisy = sample_episode(spec)
    _, _, clean = sample_episode(dataclasses.replace(spec, disturbance=0.0))
    assert _deviation(noisy) > 1.0 > _deviation(clean) + 0.3, "gusts push the expert well off its path"
    again = sample_episode(spec)[2]
    assert np.array_equal(again.trajectory.states, noisy.trajectory.states), "seeded"
